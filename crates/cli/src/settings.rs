//! Settings: `configs/default.toml` merged with the user's `--config` file
//! (`ringaug_core::settings`, the one resolver the Python package and the fuzz targets call too),
//! read into every section's type and validated before any command runs.

use anyhow::{Context as _, bail};
use serde::Deserialize;
use std::path::Path;

/// `[decode]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecodeSettings {
    /// Largest record payload (MiB).
    pub max_record_mib: u64,
    /// Skip corrupt records.
    pub skip_corrupt: bool,
}

/// `[inspect]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InspectSettings {
    /// Montage scale.
    pub montage_scale: f64,
    /// Box line width (px).
    pub line_width_px: u32,
    /// Samples per box edge.
    pub edge_samples: usize,
    /// BEV half extent (m).
    pub bev_half_extent_m: f64,
    /// BEV resolution (px/m).
    pub bev_px_per_m: f64,
}

/// `[export]`: how `ringaug epochs` and `ringaug export` write views.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportSettings {
    /// Output size of every view, `HxW`, multiples of 32.
    pub size: String,
    /// JPEG quality.
    pub jpeg_quality: u8,
}

/// All settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Decoding.
    pub decode: DecodeSettings,
    /// `ringaug inspect`.
    pub inspect: InspectSettings,
    /// Ground-plane fit.
    pub ground: ringaug_freespace::GroundConfig,
    /// Freespace maps.
    pub freespace: ringaug_freespace::FreespaceConfig,
    /// `ringaug build`.
    pub build: ringaug_decompose::BuildConfig,
    /// Recomposition (`ringaug sample`).
    pub recompose: ringaug_recompose::RecomposeConfig,
    /// Epochs and exports.
    pub export: ExportSettings,
}

/// The recomposition settings with `--cameras` applied: a comma-separated list of Waymo camera
/// names (`FRONT`, `FRONT_LEFT`, `FRONT_RIGHT`, `SIDE_LEFT`, `SIDE_RIGHT`), validated.
pub fn with_cameras(
    recompose: &ringaug_recompose::RecomposeConfig,
    cameras: Option<&str>,
) -> anyhow::Result<ringaug_recompose::RecomposeConfig> {
    let mut cfg = recompose.clone();
    if let Some(list) = cameras {
        cfg.cameras = list
            .split(',')
            .map(|n| {
                let n = n.trim();
                ringaug_decode::CameraName::parse(n).with_context(|| {
                    format!("--cameras: unknown camera {n:?} (FRONT, FRONT_LEFT, FRONT_RIGHT, SIDE_LEFT, SIDE_RIGHT)")
                })
            })
            .collect::<anyhow::Result<_>>()?;
        cfg.validate().context("--cameras")?;
    }
    Ok(cfg)
}

impl Settings {
    /// The defaults, overridden by `path` if given.
    pub fn resolve(path: Option<&Path>) -> anyhow::Result<Self> {
        let layered = ringaug_core::settings::resolve(path)?;
        let settings: Settings =
            layered.table.try_into().with_context(|| format!("config {}", layered.name))?;
        settings.validate()?;
        Ok(settings)
    }

    fn validate(&self) -> anyhow::Result<()> {
        let i = &self.inspect;
        if self.decode.max_record_mib == 0 || self.decode.max_record_mib > 4096 {
            bail!("decode.max_record_mib must be in 1..=4096, got {}", self.decode.max_record_mib);
        }
        if !(i.montage_scale > 0.0 && i.montage_scale <= 1.0) {
            bail!("inspect.montage_scale must be in (0, 1], got {}", i.montage_scale);
        }
        if !(1..=16).contains(&i.line_width_px) {
            bail!("inspect.line_width_px must be in 1..=16, got {}", i.line_width_px);
        }
        if !(1..=1000).contains(&i.edge_samples) {
            bail!("inspect.edge_samples must be in 1..=1000, got {}", i.edge_samples);
        }
        if !(i.bev_half_extent_m > 0.0
            && i.bev_half_extent_m <= 500.0
            && i.bev_px_per_m > 0.0
            && i.bev_px_per_m <= 50.0)
        {
            bail!("inspect.bev_half_extent_m must be in (0, 500] and bev_px_per_m in (0, 50]");
        }
        self.ground.validate()?;
        self.freespace.validate()?;
        self.build.validate().map_err(anyhow::Error::msg)?;
        self.recompose.validate()?;
        self.export.size.parse::<ringaug_export::Size>().context("export.size")?;
        if !(1..=100).contains(&self.export.jpeg_quality) {
            bail!("export.jpeg_quality must be in 1..=100, got {}", self.export.jpeg_quality);
        }
        Ok(())
    }
}
