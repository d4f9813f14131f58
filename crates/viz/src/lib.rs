//! # ringaug viz
//!
//! Pictures a person can check: a montage of the five ring cameras with every 3D label drawn as
//! its projected box, and a bird's-eye view of LiDAR points and boxes in the vehicle frame.
//!
//! ## Concepts
//!
//! * **Boxes follow the lens.** Waymo's cameras have strong barrel distortion, so a straight 3D
//!   edge is a curve in the image. Each of a box's 12 edges is sampled densely in 3D and every
//!   sample goes through the camera's distortion model; only consecutive valid samples are joined,
//!   and pixels outside the image are dropped (clipped at the border).
//! * **Small by design.** Images are decoded straight to a reduced size (DCT scaling) and the
//!   camera model is scaled to match, so a montage costs a fraction of a full decode.
//! * [`canvas`] has the primitives (lines, rectangles, a 5×7 bitmap font) shared by every view.

pub mod bev;
pub mod canvas;
pub mod montage;

pub use bev::{BevView, bird_eye_view};
pub use montage::{MontageOptions, camera_montage};

use ringaug_decode::ObjectClass;

/// Colour of a class in every view.
pub fn class_colour(class: ObjectClass) -> image::Rgb<u8> {
    match class {
        ObjectClass::Vehicle => image::Rgb([255, 140, 0]),
        ObjectClass::Pedestrian => image::Rgb([60, 220, 60]),
        ObjectClass::Cyclist => image::Rgb([0, 200, 255]),
        ObjectClass::Sign => image::Rgb([255, 255, 0]),
        ObjectClass::Unknown => image::Rgb([200, 200, 200]),
    }
}

/// Encode `img` as PNG and write it atomically (temporary file, then rename).
pub fn write_png(path: &std::path::Path, img: &image::RgbImage) -> std::io::Result<()> {
    use ringaug_decode::encode::{PngLevel, png_rgb, write_atomic};
    let bytes =
        png_rgb(img.width(), img.height(), img.as_raw(), PngLevel::Default).map_err(std::io::Error::other)?;
    write_atomic(path, &bytes)
}
