//! Baseline H.264 encoding with OpenH264, for our emulators' cameras: RGBA pictures in, one
//! Annex B access unit each out, with an IDR (and its SPS and PPS) at a fixed period so a
//! receiver that joins or loses packets recovers within it. The coded size is whole
//! macroblocks (640 x 360 is coded 640 x 368, as the AR.Drone's is); OpenH264 writes the
//! picture's own size as the SPS's cropping window, so every decoder (ours, ffmpeg, PyAV,
//! Foxglove) shows 640 x 360 without being told, and PaVE's display size says the same.

use openh264::encoder::{
    BitRate, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, Profile, RateControlMode, UsageType,
};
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
            // Quality by the encoder's buffer, never a skipped picture: a receiver counts every
            // frame number, and a skipped one would read as a loss.
            .rate_control_mode(RateControlMode::Bufferbased)
            .intra_frame_period(IntraFramePeriod::from_num_frames(idr_every))
            .skip_frames(false);
        let encoder = Encoder::with_api_config(OpenH264API::from_source(), config).map_err(|e| LinkError::Video {
            what: "starting the H.264 encoder".to_owned(),
            source: Some(Box::new(e)),
        })?;
        Ok(Self { encoder, width, height, coded_width, coded_height })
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
        let yuv = YUVBuffer::from_rgb_source(RgbaSliceU8::new(rgba, (self.width, self.height)));
        let bitstream = self
            .encoder
            .encode(&yuv)
            .map_err(|e| LinkError::Video { what: "encoding a picture".to_owned(), source: Some(Box::new(e)) })?;
        Ok(EncodedPicture { idr: bitstream.frame_type() == FrameType::IDR, annex_b: bitstream.to_vec() })
    }

    /// The picture size.
    pub fn size(&self) -> (u32, u32) {
        (self.width as u32, self.height as u32)
    }

    /// Makes the next picture an IDR (a receiver connected and needs one).
    pub fn force_idr(&mut self) {
        self.encoder.force_intra_frame();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::video::decode::H264Decoder;
    use crate::video::h264;

    #[test]
    fn a_picture_of_360_rows_comes_back_at_its_size_from_a_coded_368() {
        let (w, h) = (640u32, 360u32);
        let mut encoder = H264Encoder::new(w, h, 15.0, 2_000_000, 15).unwrap();
        assert_eq!(encoder.coded_size(), (640, 368));
        let mut decoder = H264Decoder::new().unwrap();
        for i in 0..3u32 {
            // A gradient that moves: rows and columns both matter.
            let rgba: Vec<u8> = (0..w * h)
                .flat_map(|p| {
                    let (x, y) = (p % w, p / w);
                    [((x + 4 * i) % 256) as u8, (y % 256) as u8, 128, 255]
                })
                .collect();
            let encoded = encoder.encode_rgba(&rgba).unwrap();
            assert_eq!(encoded.idr, i == 0);
            assert_eq!(h264::holds_idr(&encoded.annex_b), i == 0);
            let picture = decoder.decode(&encoded.annex_b, None).unwrap().unwrap();
            assert_eq!((picture.width, picture.height), (w, h), "the SPS crops to the picture");
            let err: f64 =
                picture.rgba.iter().zip(&rgba).map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs()).sum::<f64>()
                    / rgba.len() as f64;
            assert!(err < 6.0, "mean error {err} per channel");
        }
        assert!(encoder.encode_rgba(&[0; 16]).is_err(), "a picture of the wrong size is refused");
    }
}
