//! JPEG decoding of camera images, at full size or straight to a reduced size.
//!
//! Full-size decoding uses `zune-jpeg` (SIMD, the decoder inside `image`). When the caller needs
//! an image at most half as large, [`decode_reduced`] asks `jpeg-decoder` to run its inverse DCT
//! at 1/2, 1/4 or 1/8 scale, which skips most of the work instead of decoding everything and
//! resizing afterwards.

use image::RgbImage;
use zune_core::bytestream::ZCursor;
use zune_core::colorspace::ColorSpace;
use zune_core::options::DecoderOptions;

/// Why an image could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum JpegError {
    /// The bytes are not a decodable JPEG.
    #[error("JPEG decode failed: {0}")]
    Decode(String),
    /// The decoded buffer does not match its declared size.
    #[error("JPEG decoded to {got} bytes, expected {width}x{height}x3")]
    Size {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
        /// Bytes decoded.
        got: usize,
    },
}

fn to_image(width: usize, height: usize, pixels: Vec<u8>) -> Result<RgbImage, JpegError> {
    let got = pixels.len();
    let (Ok(w), Ok(h)) = (u32::try_from(width), u32::try_from(height)) else {
        return Err(JpegError::Size { width, height, got });
    };
    RgbImage::from_raw(w, h, pixels).ok_or(JpegError::Size { width, height, got })
}

/// Width and height from the JPEG header, without decoding the image.
pub fn dimensions(bytes: &[u8]) -> Result<(u32, u32), JpegError> {
    let mut decoder = JpegDecoder::new(ZCursor::new(bytes));
    decoder.decode_headers().map_err(|e| JpegError::Decode(format!("{e:?}")))?;
    let info = decoder.info().ok_or_else(|| JpegError::Decode("no header".into()))?;
    Ok((u32::from(info.width), u32::from(info.height)))
}

use zune_jpeg::JpegDecoder;

/// Decode to RGB8 at full resolution.
pub fn decode(bytes: &[u8]) -> Result<RgbImage, JpegError> {
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::RGB);
    let mut decoder = JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    let pixels = decoder.decode().map_err(|e| JpegError::Decode(format!("{e:?}")))?;
    let info = decoder.info().ok_or_else(|| JpegError::Decode("no header".into()))?;
    to_image(usize::from(info.width), usize::from(info.height), pixels)
}

/// Decode to RGB8 at the smallest DCT scale (1, 1/2, 1/4 or 1/8) whose size is still at least
/// `min_width × min_height`. The result can be larger than requested, never smaller (unless the
/// image itself is smaller); resize it afterwards for an exact size.
pub fn decode_reduced(bytes: &[u8], min_width: u32, min_height: u32) -> Result<RgbImage, JpegError> {
    let (full_w, full_h) = dimensions(bytes)?;
    if min_width * 2 > full_w || min_height * 2 > full_h {
        return decode(bytes);
    }
    let mut decoder = jpeg_decoder::Decoder::new(bytes);
    let clamp = |v: u32| u16::try_from(v.max(1)).unwrap_or(u16::MAX);
    let (w, h) =
        decoder.scale(clamp(min_width), clamp(min_height)).map_err(|e| JpegError::Decode(e.to_string()))?;
    let pixels = decoder.decode().map_err(|e| JpegError::Decode(e.to_string()))?;
    let info = decoder.info().ok_or_else(|| JpegError::Decode("no header".into()))?;
    if info.pixel_format != jpeg_decoder::PixelFormat::RGB24 {
        return Err(JpegError::Decode(format!("unsupported pixel format {:?}", info.pixel_format)));
    }
    to_image(usize::from(w), usize::from(h), pixels)
}
