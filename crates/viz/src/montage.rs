//! The five ring cameras side by side, each with every 3D label drawn as its projected box.

use crate::canvas::{label, line};
use crate::class_colour;
use image::{Rgb, RgbImage};
use rayon::prelude::*;
use ringaug_decode::{CameraName, CameraView, RingFrame, jpeg};
use ringaug_geometry::{Point3, Projection, Rigid3, Vehicle, WaymoCamera, WaymoCameraModel};

/// Why a montage could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// A camera image could not be decoded.
    #[error("camera {camera}: {source}")]
    Image {
        /// Which camera.
        camera: CameraName,
        /// Why.
        #[source]
        source: jpeg::JpegError,
    },
    /// The frame has no camera at all.
    #[error("frame has no camera images")]
    NoCameras,
}

/// How a montage is drawn.
#[derive(Clone, Copy, Debug)]
pub struct MontageOptions {
    /// Image scale relative to the stored resolution (0.25 decodes with 1/4 DCT scaling).
    pub scale: f64,
    /// Box line width (px).
    pub line_width: u32,
    /// Samples along each box edge (curves through the distortion).
    pub edge_samples: usize,
}

impl Default for MontageOptions {
    fn default() -> Self {
        Self { scale: 0.25, line_width: 2, edge_samples: 24 }
    }
}

/// Cameras left to right as they look around the car.
pub const PANORAMA_ORDER: [CameraName; 5] = [
    CameraName::SideLeft,
    CameraName::FrontLeft,
    CameraName::Front,
    CameraName::FrontRight,
    CameraName::SideRight,
];

/// Draw the 12 edges of a box seen by `model`, sampling each edge so that it bends with the lens.
pub fn draw_box(
    img: &mut RgbImage,
    model: &WaymoCameraModel,
    camera_from_vehicle: &Rigid3<WaymoCamera, Vehicle>,
    corners: &[Point3<Vehicle>; 8],
    samples: usize,
    width: u32,
    colour: Rgb<u8>,
) {
    let n = samples.max(1);
    for &(a, b) in ringaug_geometry::Box3::<Vehicle>::edges() {
        let mut previous: Option<(f64, f64)> = None;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let p = corners[a] + (corners[b] - corners[a]) * t;
            let current = match model.project_camera_point(*camera_from_vehicle * p) {
                Projection::Pixel(px) => Some((px.u, px.v)),
                _ => None,
            };
            if let (Some(p0), Some(p1)) = (previous, current) {
                line(img, p0, p1, width, colour);
            }
            previous = current;
        }
    }
}

fn panel(frame: &RingFrame, cam: &CameraView, opts: &MontageOptions) -> Result<RgbImage, VizError> {
    let target_w = (f64::from(cam.model.width_px) * opts.scale).round().max(1.0) as u32;
    let target_h = (f64::from(cam.model.height_px) * opts.scale).round().max(1.0) as u32;
    let decoded = jpeg::decode_reduced(&cam.jpeg, target_w, target_h)
        .map_err(|source| VizError::Image { camera: cam.name, source })?;
    let mut img = if decoded.dimensions() == (target_w, target_h) {
        decoded
    } else {
        image::imageops::resize(&decoded, target_w, target_h, image::imageops::FilterType::Triangle)
    };
    let model = cam.model.scaled(f64::from(target_w) / f64::from(cam.model.width_px));
    let camera_from_vehicle = cam.camera_from_frame_vehicle(&frame.global_from_vehicle);
    for l in &frame.labels {
        let corners = l.box3.corners();
        draw_box(
            &mut img,
            &model,
            &camera_from_vehicle,
            &corners,
            opts.edge_samples,
            opts.line_width,
            class_colour(l.class),
        );
    }
    let scale = (target_w / 240).max(1);
    label(&mut img, 6, 6, cam.name.as_str(), scale, Rgb([255, 255, 255]));
    Ok(img)
}

/// The five cameras in panorama order (SIDE_LEFT … SIDE_RIGHT), top-aligned, with boxes and a
/// caption line naming the segment, timestamp and label counts.
pub fn camera_montage(frame: &RingFrame, opts: &MontageOptions) -> Result<RgbImage, VizError> {
    let cams: Vec<&CameraView> = PANORAMA_ORDER.iter().filter_map(|n| frame.camera(*n)).collect();
    if cams.is_empty() {
        return Err(VizError::NoCameras);
    }
    let panels: Vec<RgbImage> = cams.par_iter().map(|c| panel(frame, c, opts)).collect::<Result<_, _>>()?;
    let gap = 4u32;
    let caption_h = 24u32;
    let width = panels.iter().map(RgbImage::width).sum::<u32>() + gap * (panels.len() as u32 - 1);
    let height = panels.iter().map(RgbImage::height).max().unwrap_or(0) + caption_h;
    let mut out = RgbImage::from_pixel(width, height, Rgb([24, 24, 24]));
    let mut x = 0i64;
    for p in &panels {
        image::imageops::overlay(&mut out, p, x, i64::from(caption_h));
        x += i64::from(p.width() + gap);
    }
    let caption = format!("{}  T {}  LABELS {}", frame.segment, frame.timestamp_micros, frame.labels.len());
    crate::canvas::text(&mut out, 6, 6, &caption, 2, Rgb([230, 230, 230]));
    Ok(out)
}
