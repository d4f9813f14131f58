//! Shared helpers of the recomposition tests: the working cameras, truth renders, metrics.
#![allow(dead_code, clippy::unwrap_used)]

use ringaug_core::CameraRgbd;
use ringaug_decode::CameraName;
use ringaug_geometry::{Box3, PinholeCamera, Rigid3, Vehicle, World as WorldFrame};
use ringaug_recompose::raster::ObjectImage;
use ringaug_synth::{PlacedObject, SceneGeometry, SensorRig, render};

/// The database's working pinholes (800 px wide) of the synthetic rig at scale 0.5.
pub fn working_cameras() -> Vec<(CameraName, PinholeCamera)> {
    SensorRig::waymo_sample(0.5)
        .unwrap()
        .cameras
        .iter()
        .map(|(n, m)| (*n, ringaug_decompose::rectify::working_camera(m, 800)))
        .collect()
}

/// `b` (vehicle frame of a pose) in the world frame of that pose: centre moved, heading from the
/// rotated axis (the boxes stay upright).
pub fn box_to_world(world_from_vehicle: &Rigid3<WorldFrame, Vehicle>, b: &Box3) -> Box3<WorldFrame> {
    b.transformed(world_from_vehicle)
}

/// Render `objects` over `statics` through camera `name`'s `cam` from `pose`.
pub fn truth_render(
    statics: &[ringaug_synth::Primitive],
    objects: &[PlacedObject],
    seed: u64,
    (name, cam): &(CameraName, PinholeCamera),
    pose: &Rigid3<WorldFrame, Vehicle>,
) -> CameraRgbd {
    render(&SceneGeometry::new(statics, objects, seed), *name, cam, pose)
}

/// A full-frame mask of an object image.
pub fn mask_of(img: Option<&ObjectImage>, w: usize, h: usize) -> (Vec<bool>, Vec<[u8; 3]>) {
    let mut m = vec![false; w * h];
    let mut c = vec![[0u8; 3]; w * h];
    if let Some(img) = img {
        for (i, _, rgb) in img.covered(w) {
            m[i] = true;
            c[i] = rgb;
        }
    }
    (m, c)
}

/// Intersection over union of two masks; `None` when both are empty.
pub fn iou(a: &[bool], b: &[bool]) -> Option<f64> {
    let (mut i, mut u) = (0usize, 0usize);
    for (x, y) in a.iter().zip(b) {
        i += usize::from(*x && *y);
        u += usize::from(*x || *y);
    }
    (u > 0).then(|| i as f64 / u as f64)
}

/// PSNR (dB, 8-bit) between two colour functions over the pixels where `over` holds.
pub fn psnr(
    over: impl Iterator<Item = usize>,
    a: impl Fn(usize) -> [u8; 3],
    b: impl Fn(usize) -> [u8; 3],
) -> f64 {
    let (mut se, mut n) = (0.0f64, 0usize);
    for i in over {
        let (p, q) = (a(i), b(i));
        se += (0..3).map(|k| (f64::from(p[k]) - f64::from(q[k])).powi(2)).sum::<f64>();
        n += 3;
    }
    psnr_of(se, n)
}

/// PSNR (dB, 8-bit) of a squared error summed over `n` channel values; 99 when there is no error
/// or nothing to compare.
pub fn psnr_of(se: f64, n: usize) -> f64 {
    if n == 0 || se == 0.0 { 99.0 } else { 10.0 * (255.0f64.powi(2) / (se / n as f64)).log10() }
}

/// The `q`-quantile (0–1) by the nearest rank; NaN when empty.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() { f64::NAN } else { s[((s.len() - 1) as f64 * q).round() as usize] }
}

/// Median.
pub fn median(v: &[f64]) -> f64 {
    quantile(v, 0.5)
}

/// "median m · p10 p · worst w · n" of a figure.
pub fn summary(v: &[f64]) -> String {
    format!(
        "median {:.3} · p10 {:.3} · worst {:.3} · n {}",
        median(v),
        quantile(v, 0.1),
        v.iter().copied().fold(f64::INFINITY, f64::min),
        v.len()
    )
}
pub mod fixture;
