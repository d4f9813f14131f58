//! Encoders for the truth files (16-bit, 8-bit and RGB PNG) and atomic writing.

use std::io::Write;

fn png(
    width: u32,
    height: u32,
    bytes: &[u8],
    colour: image::ExtendedColorType,
) -> Result<Vec<u8>, image::ImageError> {
    use image::ImageEncoder as _;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    )
    .write_image(bytes, width, height, colour)?;
    Ok(out)
}

/// PNG of 16-bit grey values (big-endian in the file, as PNG requires).
pub fn png_u16(width: u32, height: u32, data: &[u16]) -> Result<Vec<u8>, image::ImageError> {
    // image's encoder takes native-endian u16 samples as bytes.
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_ne_bytes()).collect();
    png(width, height, &bytes, image::ExtendedColorType::L16)
}

/// PNG of 8-bit grey values.
pub fn png_u8(width: u32, height: u32, data: &[u8]) -> Result<Vec<u8>, image::ImageError> {
    png(width, height, data, image::ExtendedColorType::L8)
}

/// PNG of sRGB8 pixels.
pub fn png_rgb(width: u32, height: u32, data: &[u8]) -> Result<Vec<u8>, image::ImageError> {
    png(width, height, data, image::ExtendedColorType::Rgb8)
}

/// Write `bytes` to `path` atomically.
pub fn write_file(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut f = ringaug_decode::AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}
