//! Storage (8-bit grey PNG of the cell states) and the colour view.

use crate::error::FreespaceError;
use crate::map::{CellState, FreespaceMap};
use image::{Rgb, RgbImage};
use ringaug_core::encode::{PngLevel, png_gray8, png_rgb};
use ringaug_geometry::{Box3, Vehicle};

impl FreespaceMap {
    /// The map as an 8-bit grey PNG, `cells × cells`, one pixel per cell in grid order (row 0 =
    /// front, column 0 = left), the value being the [`CellState`]: 0 invalid, 1 valid, 2 hidden
    /// and invalid, 3 hidden and free. Lossless; the cell size is not stored.
    pub fn to_png_bytes(&self) -> Result<Vec<u8>, FreespaceError> {
        let n = u32::try_from(self.cells()).map_err(|_| FreespaceError::Png("grid too large".into()))?;
        png_gray8(n, n, self.states(), PngLevel::Default).map_err(|e| FreespaceError::Png(e.to_string()))
    }

    /// Read [`Self::to_png_bytes`] back; `cell_m` is the cell size of the grid it was built on.
    /// The PNG must be an 8-bit grey square holding only the values 0–3.
    pub fn from_png_bytes(bytes: &[u8], cell_m: f64) -> Result<Self, FreespaceError> {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(FreespaceError::Png(format!("cell size must be positive, got {cell_m}")));
        }
        let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
            .map_err(|e| FreespaceError::Png(e.to_string()))?;
        let image::DynamicImage::ImageLuma8(grey) = img else {
            return Err(FreespaceError::Png(format!("expected 8-bit grey, got {:?}", img.color())));
        };
        let (w, h) = grey.dimensions();
        if w != h {
            return Err(FreespaceError::Png(format!("expected a square image, got {w}x{h}")));
        }
        Self::from_states(w as usize, cell_m, grey.into_raw())
    }
}

/// Colour of each state in [`render_png`].
pub fn state_colour(s: CellState) -> [u8; 3] {
    match s {
        CellState::Valid => [70, 180, 85],
        CellState::Invalid => [165, 45, 45],
        CellState::HiddenFree => [140, 140, 140],
        CellState::HiddenInvalid => [70, 70, 70],
    }
}

/// Pixels per cell of [`render_png`].
pub const RENDER_PX_PER_CELL: u32 = 3;

/// The map as a colour image at [`RENDER_PX_PER_CELL`] pixels per cell: green valid, red
/// invalid, light grey free but seen by no camera, dark grey neither; `boxes` outlined in
/// yellow, the ego in cyan with its heading, a faint ring every 10 m. Up is the front (+x),
/// left is +y, as in the grid.
pub fn render_png(map: &FreespaceMap, boxes: &[Box3<Vehicle>]) -> RgbImage {
    render_png_scaled(map, boxes, RENDER_PX_PER_CELL)
}

/// [`render_png`] at `px_per_cell` (1–16) pixels per cell.
pub fn render_png_scaled(map: &FreespaceMap, boxes: &[Box3<Vehicle>], px_per_cell: u32) -> RgbImage {
    let s = px_per_cell.clamp(1, 16);
    let n = map.cells() as u32;
    let mut img = RgbImage::new(n * s, n * s);
    for (i, v) in map.states().iter().enumerate() {
        let (r, c) = (i as u32 / n, i as u32 % n);
        let colour = Rgb(state_colour(CellState::from_u8(*v).unwrap_or(CellState::HiddenInvalid)));
        for dy in 0..s {
            for dx in 0..s {
                img.put_pixel(c * s + dx, r * s + dy, colour);
            }
        }
    }
    let half = map.grid().half_extent_m();
    let px_per_m = f64::from(s) / map.cell_m();
    // (x, y) in metres → (u, v) in pixels.
    let to_px = |x: f64, y: f64| ((half - y) * px_per_m, (half - x) * px_per_m);
    // Range rings every 10 m, blended.
    let (w, h) = img.dimensions();
    for v in 0..h {
        for u in 0..w {
            let (y, x) = (half - (f64::from(u) + 0.5) / px_per_m, half - (f64::from(v) + 0.5) / px_per_m);
            let rho = x.hypot(y);
            if rho > 5.0 && (rho - (rho / 10.0).round() * 10.0).abs() < 0.5 / px_per_m {
                let p = img.get_pixel_mut(u, v);
                p.0 = p.0.map(|c| c / 2 + 100);
            }
        }
    }
    for b in boxes.iter().filter(|b| b.is_valid()) {
        let corners = b.bev_corners();
        for k in 0..4 {
            let (p, q) = (corners[k], corners[(k + 1) % 4]);
            line(&mut img, to_px(p.x, p.y), to_px(q.x, q.y), Rgb([255, 225, 0]));
        }
        // A tick on the front edge's middle shows the heading.
        let front = (corners[0] + corners[1]) / 2.0;
        let c = b.center.coords.truncate();
        line(&mut img, to_px(c.x, c.y), to_px(front.x, front.y), Rgb([255, 225, 0]));
    }
    // Ego: a 4.9 × 2.0 m outline from 1.0 m behind the origin (rear axle) and an arrow.
    let ego = [(3.9, 1.0), (3.9, -1.0), (-1.0, -1.0), (-1.0, 1.0)];
    for k in 0..4 {
        let (p, q) = (ego[k], ego[(k + 1) % 4]);
        line(&mut img, to_px(p.0, p.1), to_px(q.0, q.1), Rgb([0, 230, 255]));
    }
    line(&mut img, to_px(0.0, 0.0), to_px(6.0, 0.0), Rgb([0, 230, 255]));
    line(&mut img, to_px(6.0, 0.0), to_px(4.8, 0.8), Rgb([0, 230, 255]));
    line(&mut img, to_px(6.0, 0.0), to_px(4.8, -0.8), Rgb([0, 230, 255]));
    img
}

/// A 1-px line from `a` to `b` (pixel coordinates), clipped to the image.
fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), colour: Rgb<u8>) {
    let (w, h) = (f64::from(img.width()), f64::from(img.height()));
    let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil().clamp(1.0, 1e5) as usize;
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        let (u, v) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        if u >= 0.0 && v >= 0.0 && u < w && v < h {
            img.put_pixel(u as u32, v as u32, colour);
        }
    }
}

/// [`render_png`] encoded as PNG bytes (for callers without the `image` crate).
pub fn render_png_bytes(map: &FreespaceMap, boxes: &[Box3<Vehicle>]) -> Result<Vec<u8>, FreespaceError> {
    let img = render_png(map, boxes);
    png_rgb(img.width(), img.height(), img.as_raw(), PngLevel::Default)
        .map_err(|e| FreespaceError::Png(e.to_string()))
}
