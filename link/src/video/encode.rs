//! Baseline H.264 encoding with OpenH264, for our emulators' cameras: RGBA pictures in, one
//! Annex B access unit each out, with an IDR (and its SPS and PPS) at a fixed period so a
//! receiver that joins or loses packets recovers within it. The coded size is rounded up to
//! whole macroblocks (640 x 360 is coded 640 x 368, as the AR.Drone does); the rows added
//! repeat the picture's last row, and the receiver crops them.

use openh264::encoder::{BitRate, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, Profile, UsageType};
use openh264::formats::{RgbaSliceU8, YUVBuffer};
use openh264::OpenH264API;

use crate::LinkError;

/// One encoded picture.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncodedPicture {
    /// The access unit, Annex B.
    pub annex_b: Vec<u8>,
    /// Whether it is an IDR.
    pub idr: bool,
}

/// An encoder of one stream of pictures of one size.
pub struct H264Encoder {
    encoder: Encoder,
    width: usize,
    height: usize,
    coded_width: usize,
    coded_height: usize,
    padded: Vec<u8>,
}

impl std::fmt::Debug for H264Encoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "H264Encoder({} x {})", self.width, self.height)
    }
}

impl H264Encoder {
    /// An encoder of `width` x `height` pictures at `rate_hz`, `bitrate_bps`, an IDR every
    /// `idr_every` pictures.
    pub fn new(width: u32, height: u32, rate_hz: f32, bitrate_bps: u32, idr_every: u32) -> Result<Self, LinkError> {
        let (width, height) = (width as usize, height as usize);
        let (coded_width, coded_height) = (width.div_ceil(16) * 16, height.div_ceil(16) * 16);
        let config = EncoderConfig::new()
            .profile(Profile::Baseline)
            .usage_type(UsageType::CameraVideoRealTime)
            .max_frame_rate(FrameRate::from_hz(rate_hz))
            .bitrate(BitRate::from_bps(bitrate_bps))
            .intra_frame_period(IntraFramePeriod::from_num_frames(idr_every))
            .skip_frames(false);
        let encoder = Encoder::with_api_config(OpenH264API::from_source(), config).map_err(|e| LinkError::Video {
            what: "starting the H.264 encoder".to_owned(),
            source: Some(Box::new(e)),
        })?;
        Ok(Self { encoder, width, height, coded_width, coded_height, padded: Vec::new() })
    }

    /// The coded size (whole macroblocks).
    pub fn coded_size(&self) -> (u32, u32) {
        (self.coded_width as u32, self.coded_height as u32)
    }

    /// Encodes one RGBA picture of the encoder's size.
    pub fn encode_rgba(&mut self, rgba: &[u8]) -> Result<EncodedPicture, LinkError> {
        let row = self.width * 4;
        if rgba.len() != row * self.height {
            return Err(LinkError::Video {
                what: format!("a picture of {} bytes, expected {} x {} RGBA", rgba.len(), self.width, self.height),
                source: None,
            });
        }
        self.padded.clear();
        for y in 0..self.coded_height {
            let src = &rgba[y.min(self.height - 1) * row..][..row];
            self.padded.extend_from_slice(src);
            // Columns past the picture repeat its last pixel.
            for _ in self.width..self.coded_width {
                self.padded.extend_from_slice(&src[row - 4..]);
            }
        }
        let yuv = YUVBuffer::from_rgb_source(RgbaSliceU8::new(&self.padded, (self.coded_width, self.coded_height)));
        let bitstream = self
            .encoder
            .encode(&yuv)
            .map_err(|e| LinkError::Video { what: "encoding a picture".to_owned(), source: Some(Box::new(e)) })?;
        Ok(EncodedPicture { idr: bitstream.frame_type() == FrameType::IDR, annex_b: bitstream.to_vec() })
    }

    /// Makes the next picture an IDR (a receiver connected and needs one).
    pub fn force_idr(&mut self) {
        self.encoder.force_intra_frame();
    }
}
