//! Writing one frame's five views at the output size: JPEG, and on request depth, observed
//! mask and object ids, each file atomically (temporary sibling, then rename).

use crate::error::{ExportError, io};
use crate::infos::InfoCamera;
use crate::layout::{Size, ViewLayout};
use ringaug_core::CameraRgbd;
use ringaug_core::encode::{PngLevel, depth_png, jpeg_rgb, png_gray8, png_gray16, write_atomic};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Optional layers written beside the JPEGs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Extras {
    /// Depth, 16-bit PNG, m × 256.
    pub depth: bool,
    /// Observed mask, 8-bit PNG.
    pub observed: bool,
    /// Object ids, 16-bit PNG (1 + index into the sample's `instances`).
    pub ids: bool,
}

/// How views are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ViewOptions {
    /// Output size of every view.
    pub size: Size,
    /// JPEG quality (1–100).
    pub jpeg_quality: u8,
    /// Optional layers.
    pub extras: Extras,
}

/// Lay out one view at the output size, every layer resampled (`cam` the written view's
/// camera: its intrinsics, the nominal pose); `renumber` maps an id of `src.ids` to the id of
/// the output (0 = none: the ids become 1 + the index into the frame's instances).
pub fn lay_out_view(src: &CameraRgbd, layout: &ViewLayout, renumber: &[u16]) -> CameraRgbd {
    let ids = layout
        .nearest(&src.ids, 0)
        .into_iter()
        .map(|k| renumber.get(usize::from(k)).copied().unwrap_or(0))
        .collect();
    let mut out =
        CameraRgbd::new(src.name, layout.camera, layout.rgb(&src.rgb), layout.nearest(&src.depth, 0.0), ids);
    out.observed = layout.nearest(&src.observed, false);
    out
}

/// Write one laid-out view's files under `root`, named `{stem}_{CAMERA}.jpg` etc. (`stem`
/// relative to `root`, e.g. `images/epoch_000/000012`). Returns its info entry.
pub fn write_view(
    root: &Path,
    stem: &str,
    v: &CameraRgbd,
    opts: &ViewOptions,
) -> Result<InfoCamera, ExportError> {
    let (w, h) = (v.cam.width_px, v.cam.height_px);
    let name = v.name.as_str();
    let rel = |suffix: &str| format!("{stem}_{name}{suffix}");
    let put = |rel: &str, encoded: Result<Vec<u8>, ringaug_core::encode::EncodeError>| {
        let path = root.join(rel);
        let bytes = encoded.map_err(|source| ExportError::Encode { path: path.clone(), source })?;
        write_atomic(&path, &bytes).map_err(io(&path))
    };
    let mut info = InfoCamera::new(&v.cam, rel(".jpg"));
    put(&info.img_path, jpeg_rgb(w, h, &v.rgb, opts.jpeg_quality))?;
    if opts.extras.depth {
        let p = rel("_depth.png");
        put(&p, depth_png(w, h, &v.depth, PngLevel::Fast))?;
        info.depth_path = Some(p);
    }
    if opts.extras.observed {
        let p = rel("_observed.png");
        let m: Vec<u8> = v.observed.iter().map(|o| if *o { 255 } else { 0 }).collect();
        put(&p, png_gray8(w, h, &m, PngLevel::Fast))?;
        info.observed_path = Some(p);
    }
    if opts.extras.ids {
        let p = rel("_ids.png");
        put(&p, png_gray16(w, h, &v.ids, PngLevel::Fast))?;
        info.ids_path = Some(p);
    }
    Ok(info)
}
