//! `[recompose]` settings: the paper's Waymo-Ring defaults, validated on load.

use crate::raster::MAX_TRIANGLE_PX;
use ringaug_core::{CameraName, ObjectClass};
use serde::{Deserialize, Serialize};

/// How a database object is matched to a sampled position.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ViewRule {
    /// Rotate the object about the vehicle z axis from its source bearing to the target bearing
    /// and add the same angle to its yaw, so the ego sees the side its source camera saw
    /// (docs/design.md#view-consistent-placement). Distance rule `r_target > r_source · (1 − d_r)`.
    Consistent,
    /// The paper's rule: keep the yaw, same lateral side (`y_source · y_target > 0` in the
    /// vehicle frame), and the same distance rule.
    Paper,
}

/// How the object is drawn among the candidates that satisfy the view rule.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ClassBalance {
    /// Uniform over the candidate objects (classes as frequent as in the database).
    Objects,
    /// Uniform over the classes that have a candidate, then over that class's candidates.
    Classes,
}

/// Which part of a placed box's BEV footprint must lie on valid freespace cells.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FootprintCheck {
    /// The cell of the box centre.
    Centre,
    /// The cells of the four bottom corners and of the centre.
    Corners,
    /// Every cell the footprint polygon overlaps.
    All,
}

/// Which segments' raw scenes a sample may use (sparse supervision, the paper's two stages).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RawScenes {
    /// Every segment's (the full-label setting).
    All,
    /// Only the fully annotated segments'; the others give their empty scene (fine-tuning).
    FullyAnnotated,
}

/// Settings of recomposition (`ringaug sample`, `ringaug epochs`, the Python `Augmenter`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecomposeConfig {
    /// Share of samples drawn from the empty scene (r_empty).
    pub r_empty: f64,
    /// Consecutive indices whose raw/empty mix is exact (a batch of this size holds
    /// `round(r_empty · mix_block)` empty scenes).
    pub mix_block: usize,
    /// A sample holds between `min_objects` and `max_objects` objects (originals included).
    pub min_objects: usize,
    /// See `min_objects`.
    pub max_objects: usize,
    /// Positions drawn per wanted insertion before giving up (placement can fail).
    pub attempt_factor: f64,
    /// Occlusion thresholds τ_o; one is drawn per sample.
    pub occlusion_thresholds: Vec<f64>,
    /// Distance rule: an object may come at most this share closer than its source (d_r).
    pub d_r: f64,
    /// View rule.
    pub view_rule: ViewRule,
    /// Class balance.
    pub class_balance: ClassBalance,
    /// Sparse supervision: insert only objects flagged `sparse_keep`.
    pub sparse_only: bool,
    /// Which segments may give raw scenes (the others give their empty scene).
    pub raw_scenes: RawScenes,
    /// Footprint test against the freespace map.
    pub footprint: FootprintCheck,
    /// Placed box centres at least this far from the vehicle origin (m, BEV).
    pub min_range_m: f64,
    /// ... and at most this far (m, BEV).
    pub max_range_m: f64,
    /// Gap that placed boxes keep from every other box (m); 0 = no overlap.
    pub collision_margin_m: f64,
    /// An insertion needs at least this many rendered pixels over all cameras.
    pub min_pixels: usize,
    /// A scene pixel hides an object pixel only when nearer by more than this (m) ...
    pub depth_tolerance_m: f64,
    /// ... plus this share of the object's depth (the scene's depth is estimated).
    pub depth_tolerance_ratio: f64,
    /// Mesh triangles whose screen bounding box is wider or taller than this are skipped (px).
    pub max_triangle_px: f64,
    /// Largest side of a point's footprint splat (px).
    pub max_footprint_px: f64,
    /// The cameras of the sample's rig, any non-empty subset of the database's, e.g.
    /// `["FRONT"]` (the paper's Waymo-Mono setting): a sample holds these cameras only, in
    /// Waymo's order, objects are placed where one of them sees the ground, labelled from their
    /// pixels, and a moved rig is re-rendered from their views alone. Default: all five (then
    /// absent from the resolved settings a run records).
    #[serde(default = "all_cameras", skip_serializing_if = "is_all_cameras")]
    pub cameras: Vec<CameraName>,
    /// Rig perturbation (`[recompose.rig]`).
    pub rig: crate::rig::RigConfig,
    /// Clips for temporal detectors (`[recompose.clip]`; [`Recomposer::clip`](crate::Recomposer::clip)).
    /// Absent from the resolved settings a run records while at its defaults.
    #[serde(default, skip_serializing_if = "ClipConfig::is_default")]
    pub clip: ClipConfig,
    /// Object models a process keeps in memory (MiB, their levels of detail included; 0 keeps the
    /// model last read only), the least recently used given up first and read again when drawn
    /// again: what a dataloader worker holds beyond its sample's buffers. It changes no sample,
    /// so it is not part of the settings a run records (a run resumed with another budget is the
    /// same run).
    #[serde(default = "default_model_cache_mb", skip_serializing)]
    pub model_cache_mb: usize,
}

fn default_model_cache_mb() -> usize {
    crate::models::DEFAULT_MODEL_CACHE_BYTES >> 20
}

fn all_cameras() -> Vec<CameraName> {
    CameraName::ALL.to_vec()
}

fn is_all_cameras(cameras: &[CameraName]) -> bool {
    cameras == CameraName::ALL
}

impl Default for RecomposeConfig {
    fn default() -> Self {
        Self {
            r_empty: 0.5,
            mix_block: 16,
            min_objects: 10,
            max_objects: 50,
            attempt_factor: 3.0,
            occlusion_thresholds: vec![0.1, 0.3, 0.5, 0.7],
            d_r: 0.2,
            view_rule: ViewRule::Consistent,
            class_balance: ClassBalance::Objects,
            sparse_only: false,
            raw_scenes: RawScenes::All,
            footprint: FootprintCheck::All,
            min_range_m: 4.0,
            max_range_m: 50.0,
            collision_margin_m: 0.0,
            min_pixels: 30,
            depth_tolerance_m: 0.05,
            depth_tolerance_ratio: 0.01,
            max_triangle_px: 64.0,
            max_footprint_px: 6.0,
            cameras: all_cameras(),
            rig: crate::rig::RigConfig::default(),
            clip: ClipConfig::default(),
            model_cache_mb: default_model_cache_mb(),
        }
    }
}

/// `[recompose.clip]`: how clips are cut and how their inserted objects move.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ClipConfig {
    /// Frames per clip (L).
    pub len: usize,
    /// Frames of the segment from one frame of a clip to the next (1: consecutive frames).
    pub stride: usize,
    /// Share of the inserted objects that move (the others stand still).
    pub moving_share: f64,
    /// Speed of a moving vehicle, uniform in [min, max] (m/s).
    pub vehicle_speed_mps: [f64; 2],
    /// Speed of a moving pedestrian (m/s).
    pub pedestrian_speed_mps: [f64; 2],
    /// Speed of a moving cyclist (m/s).
    pub cyclist_speed_mps: [f64; 2],
}

impl Default for ClipConfig {
    fn default() -> Self {
        Self {
            len: 4,
            stride: 1,
            moving_share: 0.5,
            vehicle_speed_mps: [2.0, 12.0],
            pedestrian_speed_mps: [0.5, 1.8],
            cyclist_speed_mps: [2.0, 7.0],
        }
    }
}

impl ClipConfig {
    /// Whether these are the defaults (then absent from the resolved settings a run records).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Check every value: (key, message) of the first one out of range.
    pub fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        // A clip holds its frames' scenes and, under a rig motion, their neighbouring frames'
        // static views at once: 16 frames are about 2 GB at the working resolution.
        if !(1..=16).contains(&self.len) {
            return Err(("clip.len", "must be in 1..=16"));
        }
        if !(1..=20).contains(&self.stride) {
            return Err(("clip.stride", "must be in 1..=20"));
        }
        if !(0.0..=1.0).contains(&self.moving_share) {
            return Err(("clip.moving_share", "must be in [0, 1]"));
        }
        for (key, [lo, hi]) in [
            ("clip.vehicle_speed_mps", self.vehicle_speed_mps),
            ("clip.pedestrian_speed_mps", self.pedestrian_speed_mps),
            ("clip.cyclist_speed_mps", self.cyclist_speed_mps),
        ] {
            if !(lo >= 0.0 && lo <= hi && hi <= 60.0) {
                return Err((key, "must be [min, max] with 0 ≤ min ≤ max ≤ 60"));
            }
        }
        Ok(())
    }

    /// The speed range of `class` (m/s).
    pub(crate) fn speed_of(&self, class: ObjectClass) -> [f64; 2] {
        match class {
            ObjectClass::Pedestrian => self.pedestrian_speed_mps,
            ObjectClass::Cyclist => self.cyclist_speed_mps,
            _ => self.vehicle_speed_mps,
        }
    }
}

/// A setting out of range; names the key.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("recompose.{key}: {message}")]
pub struct ConfigError {
    /// The key.
    pub key: &'static str,
    /// What is wrong.
    pub message: String,
}

impl RecomposeConfig {
    /// The cameras a sample keeps: `None` for the whole ring (every camera the database has),
    /// else [`RecomposeConfig::cameras`].
    pub fn camera_subset(&self) -> Option<&[CameraName]> {
        (!is_all_cameras(&self.cameras)).then_some(self.cameras.as_slice())
    }

    /// Check every value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &'static str, message: &str| Err(ConfigError { key, message: message.into() });
        if !(0.0..=1.0).contains(&self.r_empty) {
            return bad("r_empty", "must be in [0, 1]");
        }
        if !(1..=4096).contains(&self.mix_block) {
            return bad("mix_block", "must be in 1..=4096");
        }
        if self.min_objects > self.max_objects || self.max_objects > 500 {
            return bad("min_objects", "min_objects ≤ max_objects ≤ 500 is required");
        }
        if self.model_cache_mb > 1 << 20 {
            return bad("model_cache_mb", "must be at most 1048576 (MiB)");
        }
        if !(self.attempt_factor >= 1.0 && self.attempt_factor <= 100.0) {
            return bad("attempt_factor", "must be in [1, 100]");
        }
        if self.occlusion_thresholds.is_empty()
            || self.occlusion_thresholds.iter().any(|t| !(0.0..=1.0).contains(t))
        {
            return bad("occlusion_thresholds", "must be a non-empty list of values in [0, 1]");
        }
        if !(0.0..1.0).contains(&self.d_r) {
            return bad("d_r", "must be in [0, 1)");
        }
        if !(self.min_range_m >= 0.0 && self.min_range_m < self.max_range_m && self.max_range_m <= 200.0) {
            return bad("min_range_m", "0 ≤ min_range_m < max_range_m ≤ 200 is required");
        }
        if !(0.0..=10.0).contains(&self.collision_margin_m) {
            return bad("collision_margin_m", "must be in [0, 10]");
        }
        if self.min_pixels == 0 {
            return bad("min_pixels", "must be at least 1");
        }
        if !(0.0..=5.0).contains(&self.depth_tolerance_m)
            || !(0.0..=0.5).contains(&self.depth_tolerance_ratio)
        {
            return bad(
                "depth_tolerance_m",
                "depth_tolerance_m in [0, 5] and depth_tolerance_ratio in [0, 0.5]",
            );
        }
        if !(self.max_triangle_px >= 1.0 && self.max_triangle_px <= f64::from(MAX_TRIANGLE_PX)) {
            return bad("max_triangle_px", &format!("must be in [1, {MAX_TRIANGLE_PX}]"));
        }
        if !(self.max_footprint_px >= 1.0 && self.max_footprint_px <= 64.0) {
            return bad("max_footprint_px", "must be in [1, 64]");
        }
        let mut names = self.cameras.clone();
        names.sort();
        names.dedup();
        if self.cameras.is_empty() || names.len() != self.cameras.len() {
            return bad("cameras", "must name at least one camera, each once");
        }
        self.clip.validate().map_err(|(key, message)| ConfigError { key, message: message.into() })?;
        self.rig.validate().map_err(|(key, message)| ConfigError { key, message: message.into() })
    }
}
