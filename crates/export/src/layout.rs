//! One fixed image size for all five views: each camera scaled by the same factor (the output
//! width over its working width, both axes alike, never stretched), then cropped or padded
//! vertically, its intrinsics updated to match.
//!
//! Pixel coordinates put (0, 0) at the top-left corner of the first pixel, so scaling the image
//! by `s` scales every image coordinate by `s` exactly; the crop shifts `c_y` by whole pixels.
//! The crop window is centred on the camera's own principal point (clamped inside the image),
//! so each view keeps its horizon band (docs/mmdet3d.md#view-layout); a view shorter than the output
//! is padded with black at the bottom, where the principal point stays valid.

use crate::error::ExportError;
use ringaug_geometry::PinholeCamera;
use std::fmt;
use std::str::FromStr;

/// An output image size (px), both sides multiples of 32.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Size {
    /// Height (px).
    pub height_px: u32,
    /// Width (px).
    pub width_px: u32,
}

impl Size {
    /// PETR's input granularity: both sides must be multiples of this.
    pub const MULTIPLE: u32 = 32;

    /// A checked size.
    pub fn new(height_px: u32, width_px: u32) -> Result<Self, ExportError> {
        let bad =
            |why: &str| Err(ExportError::Size { size: format!("{height_px}x{width_px}"), why: why.into() });
        if height_px == 0 || width_px == 0 {
            return bad("both sides must be positive");
        }
        if !height_px.is_multiple_of(Self::MULTIPLE) || !width_px.is_multiple_of(Self::MULTIPLE) {
            return bad("both sides must be multiples of 32 (PETR pads to 32 otherwise)");
        }
        if height_px > 8192 || width_px > 8192 {
            return bad("at most 8192 px a side");
        }
        Ok(Self { height_px, width_px })
    }
}

impl FromStr for Size {
    type Err = ExportError;
    /// `HxW`, e.g. `352x800`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ExportError::Size { size: s.into(), why: "expected HxW, e.g. 352x800".into() };
        let (h, w) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        let (h, w) = (h.trim().parse().map_err(|_| bad())?, w.trim().parse().map_err(|_| bad())?);
        Self::new(h, w)
    }
}

impl fmt::Display for Size {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.height_px, self.width_px)
    }
}

/// How one camera's working image becomes an output view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewLayout {
    /// The working camera.
    pub source: PinholeCamera,
    /// Scale factor (output width ÷ working width).
    pub scale: f64,
    /// First row of the scaled image kept (px).
    pub crop_y_px: u32,
    /// The output view's camera: intrinsics scaled and shifted, same pose.
    pub camera: PinholeCamera,
}

impl ViewLayout {
    /// The layout of `source` at `size`.
    pub fn new(source: &PinholeCamera, size: Size) -> Self {
        let scale = f64::from(size.width_px) / f64::from(source.width_px);
        let scaled_h = (f64::from(source.height_px) * scale).floor() as i64;
        let h = i64::from(size.height_px);
        let centred = (source.intrinsics.c_y_px * scale - h as f64 / 2.0).round() as i64;
        let crop_y_px = centred.clamp(0, (scaled_h - h).max(0)) as u32;
        let camera = source.resized_cropped(scale, 0.0, f64::from(crop_y_px), size.width_px, size.height_px);
        Self { source: *source, scale, crop_y_px, camera }
    }

    /// The rows of the working image this view reads (every layer, the RGB filter's taps
    /// included); empty when it reads none (the view is all padding).
    pub fn source_rows(&self) -> std::ops::Range<usize> {
        let sh = self.source.height_px as usize;
        let (_, h) = self.out_dims();
        if self.scale == 1.0 {
            let a = (self.crop_y_px as usize).min(sh);
            return a..(a + h).min(sh);
        }
        let (first, last) = (self.source_of(0, 0).1, self.source_of(0, h.saturating_sub(1)).1);
        if first >= sh as f64 {
            return sh..sh;
        }
        let nearest = |y: f64| (y.floor() as usize).min(sh - 1);
        let lo = taps(first, self.scale, sh).iter().map(|t| t.0).chain([nearest(first)]).min().unwrap_or(0);
        let last = last.min(sh as f64 - 0.5);
        let hi =
            taps(last, self.scale, sh).iter().map(|t| t.0).chain([nearest(last)]).max().unwrap_or(sh - 1);
        lo..hi + 1
    }

    fn out_dims(&self) -> (usize, usize) {
        (self.camera.width_px as usize, self.camera.height_px as usize)
    }

    /// Output pixel (x, y) → the source position of its centre (source px, continuous).
    fn source_of(&self, x: usize, y: usize) -> (f64, f64) {
        ((x as f64 + 0.5) / self.scale, (y as f64 + f64::from(self.crop_y_px) + 0.5) / self.scale)
    }

    /// Nearest-neighbour resampling of any per-pixel layer; `fill` where the view is padded.
    pub fn nearest<T: Copy>(&self, src: &[T], fill: T) -> Vec<T> {
        let (sw, sh) = (self.source.width_px as usize, self.source.height_px as usize);
        let (w, h) = self.out_dims();
        let mut out = Vec::with_capacity(w * h);
        if self.scale == 1.0 {
            for y in 0..h {
                let sy = y + self.crop_y_px as usize;
                if sy < sh {
                    out.extend_from_slice(&src[sy * sw..(sy + 1) * sw]);
                } else {
                    out.extend(std::iter::repeat_n(fill, w));
                }
            }
            return out;
        }
        let cols: Vec<usize> =
            (0..w).map(|x| (self.source_of(x, 0).0.floor() as usize).min(sw - 1)).collect();
        for y in 0..h {
            let sy = self.source_of(0, y).1.floor() as usize;
            if sy >= sh {
                out.extend(std::iter::repeat_n(fill, w));
                continue;
            }
            out.extend(cols.iter().map(|&sx| src[sy * sw + sx]));
        }
        out
    }

    /// The RGB view: a plain copy at scale 1, else a separable triangle filter whose support
    /// widens with the reduction (an area-correct average when shrinking, bilinear when
    /// enlarging); black where padded.
    pub fn rgb(&self, src: &[u8]) -> Vec<u8> {
        if self.scale == 1.0 {
            let px: Vec<[u8; 3]> = self.nearest(as_pixels(src), [0, 0, 0]);
            return px.into_iter().flatten().collect();
        }
        let (sw, sh) = (self.source.width_px as usize, self.source.height_px as usize);
        let (w, h) = self.out_dims();
        let cols: Vec<Taps> = (0..w).map(|x| taps(self.source_of(x, 0).0, self.scale, sw)).collect();
        let mut out = vec![0u8; w * h * 3];
        let mut row = vec![[0f32; 3]; w];
        for y in 0..h {
            let sy = self.source_of(0, y).1;
            if sy >= sh as f64 {
                continue;
            }
            let rows = taps(sy, self.scale, sh);
            row.iter_mut().for_each(|p| *p = [0.0; 3]);
            for &(r, wr) in &rows {
                let line = &src[r * sw * 3..(r + 1) * sw * 3];
                for (acc, c) in row.iter_mut().zip(&cols) {
                    for &(x, wc) in c {
                        let wgt = wr * wc;
                        for k in 0..3 {
                            acc[k] += wgt * f32::from(line[x * 3 + k]);
                        }
                    }
                }
            }
            for (x, acc) in row.iter().enumerate() {
                for k in 0..3 {
                    out[(y * w + x) * 3 + k] = acc[k].round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        out
    }
}

/// (source index, weight) pairs of one output sample; the weights sum to 1.
type Taps = Vec<(usize, f32)>;

fn taps(centre: f64, scale: f64, n: usize) -> Taps {
    let support = (1.0 / scale).max(1.0);
    let lo = (centre - support - 0.5).floor().max(0.0) as usize;
    let hi = ((centre + support + 0.5).ceil() as usize).min(n);
    let mut t: Taps = (lo..hi)
        .filter_map(|i| {
            let d = ((i as f64 + 0.5) - centre).abs() / support;
            (d < 1.0).then_some((i, (1.0 - d) as f32))
        })
        .collect();
    if t.is_empty() {
        t.push(((centre.floor().max(0.0) as usize).min(n - 1), 1.0));
    }
    let sum: f32 = t.iter().map(|(_, w)| w).sum();
    t.iter_mut().for_each(|(_, w)| *w /= sum);
    t
}

/// The RGB bytes as pixels (no copy).
fn as_pixels(src: &[u8]) -> &[[u8; 3]] {
    let (px, rest) = src.as_chunks::<3>();
    debug_assert!(rest.is_empty());
    px
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ringaug_geometry::{PinholeIntrinsics, Point3, Rigid3};

    fn cam(w: u32, h: u32, cy: f64) -> PinholeCamera {
        PinholeCamera {
            intrinsics: PinholeIntrinsics {
                f_x_px: 700.0,
                f_y_px: 700.0,
                c_x_px: w as f64 / 2.0,
                c_y_px: cy,
            },
            width_px: w,
            height_px: h,
            vehicle_from_camera: Rigid3::identity(),
        }
    }

    #[test]
    fn sizes_parse_and_must_be_multiples_of_32() {
        assert_eq!("352x800".parse::<Size>().ok(), Some(Size { height_px: 352, width_px: 800 }));
        for bad in ["350x800", "352x", "x800", "0x800", "352*800", "-32x64"] {
            assert!(bad.parse::<Size>().is_err(), "{bad}");
        }
    }

    /// A view reads no row outside `source_rows`: rows outside it overwritten with noise give
    /// the same view, every layer; and it reads the first and last of them.
    #[test]
    fn a_view_reads_its_source_rows_alone() {
        let cases = [
            (800, 533, 264.0, (352, 800)),
            (800, 369, 184.0, (352, 800)),
            (800, 533, 264.0, (256, 704)),
            (800, 369, 184.0, (224, 416)),
            (800, 300, 150.0, (352, 800)),
        ];
        for (w, h, cy, size) in cases {
            let l = ViewLayout::new(&cam(w, h, cy), Size::new(size.0, size.1).unwrap());
            let rows = l.source_rows();
            assert!(!rows.is_empty() && rows.end <= h as usize, "{rows:?}");
            let n = (w * h) as usize;
            let rgb: Vec<u8> = (0..3 * n).map(|i| (i * 37 % 251) as u8).collect();
            let ids: Vec<u32> = (0..n as u32).collect();
            let noisy = |row: usize| !rows.contains(&row);
            let rgb2: Vec<u8> = rgb
                .iter()
                .enumerate()
                .map(|(i, v)| if noisy(i / 3 / w as usize) { v ^ 0x5a } else { *v })
                .collect();
            let ids2: Vec<u32> = ids
                .iter()
                .enumerate()
                .map(|(i, v)| if noisy(i / w as usize) { u32::MAX } else { *v })
                .collect();
            assert_eq!(l.rgb(&rgb), l.rgb(&rgb2), "{size:?} of {w}x{h}: rgb");
            assert_eq!(l.nearest(&ids, 0), l.nearest(&ids2, 0), "{size:?} of {w}x{h}: nearest");
            // Tight: a change in its first or last row shows.
            for edge in [rows.start, rows.end - 1] {
                let mut rgb3 = rgb.clone();
                rgb3[edge * w as usize * 3..(edge + 1) * w as usize * 3].iter_mut().for_each(|v| *v ^= 0x5a);
                assert_ne!(l.rgb(&rgb), l.rgb(&rgb3), "{size:?} of {w}x{h}: row {edge} is read");
            }
        }
    }

    /// A point projected by the source camera and by the output camera lands on the same
    /// content: the output pixel it falls in was sampled from the source pixel it falls in.
    #[test]
    fn output_intrinsics_follow_the_crop_and_the_scale() {
        for (w, h, cy, size) in
            [(800, 533, 270.0, (352, 800)), (800, 369, 180.0, (352, 800)), (800, 533, 270.0, (224, 416))]
        {
            let src_cam = cam(w, h, cy);
            let l = ViewLayout::new(&src_cam, Size::new(size.0, size.1).unwrap());
            // Each source pixel holds its own index: nearest resampling must return the index
            // of the source pixel under the projected point.
            let src: Vec<u32> = (0..w * h).collect();
            let out = l.nearest(&src, u32::MAX);
            for &(x, y, z) in &[(0.3, 0.1, 5.0), (-1.2, 0.4, 9.0), (2.0, -0.5, 7.0)] {
                let p = Point3::new(x, y, z);
                let (a, b) =
                    (src_cam.project_camera_point(p).unwrap(), l.camera.project_camera_point(p).unwrap());
                let (ox, oy) = (b.u.floor() as usize, b.v.floor() as usize);
                if !l.camera.contains(b)
                    || (b.u.fract() - 0.5).abs() > 0.49
                    || (b.v.fract() - 0.5).abs() > 0.49
                {
                    continue;
                }
                let s = out[oy * size.1 as usize + ox];
                let (sx, sy) = (s % w, s / w);
                // Source pixel of the output pixel's centre vs the projected source position.
                assert!((f64::from(sx) + 0.5 - a.u).abs() <= 0.5 / l.scale + 0.5, "{a:?} {b:?} {sx}");
                assert!((f64::from(sy) + 0.5 - a.v).abs() <= 0.5 / l.scale + 0.5, "{a:?} {b:?} {sy}");
            }
        }
    }

    #[test]
    fn crop_is_centred_on_the_principal_point_and_short_views_pad_at_the_bottom() {
        let l = ViewLayout::new(&cam(800, 533, 270.0), Size::new(352, 800).unwrap());
        assert_eq!(l.crop_y_px, 94);
        assert!((l.camera.intrinsics.c_y_px - 176.0).abs() < 1.0);
        let short = ViewLayout::new(&cam(800, 300, 150.0), Size::new(352, 800).unwrap());
        assert_eq!(short.crop_y_px, 0);
        let rgb = short.rgb(&vec![200u8; 800 * 300 * 3]);
        assert_eq!(rgb.len(), 800 * 352 * 3);
        assert!(rgb[..800 * 300 * 3].iter().all(|v| *v == 200));
        assert!(rgb[800 * 300 * 3..].iter().all(|v| *v == 0));
    }

    #[test]
    fn shrinking_averages_and_keeps_a_flat_image_flat() {
        let l = ViewLayout::new(&cam(800, 533, 270.0), Size::new(160, 384).unwrap());
        let rgb = l.rgb(&vec![77u8; 800 * 533 * 3]);
        assert!(rgb.iter().all(|v| *v == 77));
        // A one-pixel stripe pattern averages to its mean.
        let stripes: Vec<u8> =
            (0..800 * 533).flat_map(|i| if i % 2 == 0 { [0u8; 3] } else { [200u8; 3] }).collect();
        let out = l.rgb(&stripes);
        let mean = out.iter().map(|v| f64::from(*v)).sum::<f64>() / out.len() as f64;
        assert!((mean - 100.0).abs() < 3.0, "{mean}");
    }
}
