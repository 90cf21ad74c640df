//! H.264 decoding with OpenH264 (the `openh264` crate, built from its bundled source): one
//! access unit in, the picture it completes out, cropped to the size to show and converted to
//! RGBA for the screen. OpenH264's error concealment stays off, so a unit that refers to a
//! picture we never had fails here instead of painting garbage; [`super::feed`] then waits for
//! the next IDR.

use openh264::decoder::{DecodedYUV, Decoder, DecoderConfig, Flush};
use openh264::formats::YUVSource;
use openh264::OpenH264API;

use super::Picture;
use crate::LinkError;

/// A decoder of one stream.
pub struct H264Decoder {
    decoder: Decoder,
}

impl std::fmt::Debug for H264Decoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("H264Decoder")
    }
}

/// The picture a unit completed, in I420 planes of the shown size, and as RGBA.
fn picture(yuv: &DecodedYUV<'_>, show: Option<(u32, u32)>) -> Picture {
    let (coded_w, coded_h) = yuv.dimensions();
    let (w, h) = match show {
        Some((w, h)) => ((w as usize).min(coded_w), (h as usize).min(coded_h)),
        None => (coded_w, coded_h),
    };
    // Chroma of an odd size rounds up (4:2:0).
    let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
    let (ys, us, vs) = yuv.strides();
    let plane = |data: &[u8], stride: usize, pw: usize, ph: usize| -> Vec<u8> {
        let mut out = Vec::with_capacity(pw * ph);
        for row in 0..ph {
            out.extend_from_slice(&data[row * stride..row * stride + pw]);
        }
        out
    };
    let mut rgba_coded = vec![0u8; coded_w * coded_h * 4];
    yuv.write_rgba8(&mut rgba_coded);
    let mut rgba = Vec::with_capacity(w * h * 4);
    for row in 0..h {
        rgba.extend_from_slice(&rgba_coded[row * coded_w * 4..row * coded_w * 4 + w * 4]);
    }
    Picture {
        width: w as u32,
        height: h as u32,
        y: plane(yuv.y(), ys, w, h),
        u: plane(yuv.u(), us, cw, ch),
        v: plane(yuv.v(), vs, cw, ch),
        rgba,
    }
}

impl H264Decoder {
    /// A decoder with concealment off, handing each picture out as soon as it is complete.
    pub fn new() -> Result<Self, LinkError> {
        let config = DecoderConfig::new().flush_after_decode(Flush::NoFlush);
        let decoder = Decoder::with_api_config(OpenH264API::from_source(), config).map_err(|e| LinkError::Video {
            what: "starting the H.264 decoder".to_owned(),
            source: Some(Box::new(e)),
        })?;
        Ok(Self { decoder })
    }

    /// Decodes one access unit (Annex B); returns the picture it completes, cropped to `show`
    /// (width, height, from the top left) when given.
    pub fn decode(&mut self, annex_b: &[u8], show: Option<(u32, u32)>) -> Result<Option<Picture>, LinkError> {
        match self.decoder.decode(annex_b) {
            Ok(Some(yuv)) => Ok(Some(picture(&yuv, show))),
            Ok(None) => Ok(None),
            Err(e) => Err(LinkError::Video {
                what: format!("decoding an access unit of {} bytes", annex_b.len()),
                source: Some(Box::new(e)),
            }),
        }
    }
}
