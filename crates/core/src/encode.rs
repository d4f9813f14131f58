//! Encoders for the files ringaug writes, in one place: PNG (8- and 16-bit grey, RGB), JPEG
//! (4:2:0), depth maps in the KITTI convention (uint16 PNG of metres × 256, 0 = unknown), and
//! atomic writing of the bytes.

use image::ImageEncoder as _;
use std::io::Write as _;
use std::path::Path;

/// Why an image could not be encoded.
#[derive(Debug, thiserror::Error)]
#[error("encoding {what}: {message}")]
pub struct EncodeError {
    /// `PNG` or `JPEG`.
    pub what: &'static str,
    /// Why.
    pub message: String,
}

/// PNG compression effort.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PngLevel {
    /// Quick, larger files (truth written in bulk).
    Fast,
    /// The encoder's default (stored databases).
    Default,
    /// Quick to write and to read: fast deflate and the `Up` filter on every row, whose
    /// unfiltering is a fraction of adaptive (Paeth) filtering's cost; ~14% larger than
    /// `Fast` on depth maps (what samples decode on line).
    FastDecode,
}

fn png(
    w: u32,
    h: u32,
    bytes: &[u8],
    colour: image::ExtendedColorType,
    level: PngLevel,
) -> Result<Vec<u8>, EncodeError> {
    use image::codecs::png::{CompressionType, FilterType};
    let (compression, filter) = match level {
        PngLevel::Fast => (CompressionType::Fast, FilterType::Adaptive),
        PngLevel::Default => (CompressionType::Default, FilterType::Adaptive),
        PngLevel::FastDecode => (CompressionType::Fast, FilterType::Up),
    };
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(&mut out, compression, filter)
        .write_image(bytes, w, h, colour)
        .map_err(|e| EncodeError { what: "PNG", message: e.to_string() })?;
    Ok(out)
}

/// PNG of 8-bit grey values.
pub fn png_gray8(w: u32, h: u32, data: &[u8], level: PngLevel) -> Result<Vec<u8>, EncodeError> {
    png(w, h, data, image::ExtendedColorType::L8, level)
}

/// PNG of 16-bit grey values.
pub fn png_gray16(w: u32, h: u32, data: &[u16], level: PngLevel) -> Result<Vec<u8>, EncodeError> {
    // The encoder takes native-endian samples as bytes and writes PNG's big-endian.
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_ne_bytes()).collect();
    png(w, h, &bytes, image::ExtendedColorType::L16, level)
}

/// PNG of sRGB8 pixels.
pub fn png_rgb(w: u32, h: u32, data: &[u8], level: PngLevel) -> Result<Vec<u8>, EncodeError> {
    png(w, h, data, image::ExtendedColorType::Rgb8, level)
}

/// Depth (m, 0 = unknown) as a uint16 PNG of metres × 256, clamped to [0, 255.996] m.
pub fn depth_png(w: u32, h: u32, depth: &[f32], level: PngLevel) -> Result<Vec<u8>, EncodeError> {
    let q: Vec<u16> =
        depth.iter().map(|d| (f64::from(*d) * 256.0).round().clamp(0.0, 65535.0) as u16).collect();
    png_gray16(w, h, &q, level)
}

/// Baseline JPEG of sRGB8 pixels with 4:2:0 chroma subsampling.
pub fn jpeg_rgb(w: u32, h: u32, data: &[u8], quality: u8) -> Result<Vec<u8>, EncodeError> {
    let err = |message: String| EncodeError { what: "JPEG", message };
    let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(err(format!("{w}x{h} is too large for JPEG")));
    };
    let mut out = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut out, quality);
    enc.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_0);
    enc.encode(data, w16, h16, jpeg_encoder::ColorType::Rgb).map_err(|e| err(e.to_string()))?;
    Ok(out)
}

/// Write `bytes` to `path` atomically (temporary sibling, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut f = crate::AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}
