//! `[build]` settings: the paper's defaults for the Waymo ring, validated on load.

use serde::Deserialize;
use std::path::PathBuf;

/// Settings of `ringaug build`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BuildConfig {
    /// Working width of every rectified camera (px); height follows each camera's aspect.
    pub working_width_px: u32,
    /// IP-Basic inversion depth (m); valid depths must stay below it.
    pub max_depth_m: f64,
    /// Diamond radius of the first IP-Basic dilation (px at the working resolution).
    pub dilation_radius_px: u32,
    /// Square radius of the large-hole fill (px).
    pub hole_fill_radius_px: u32,
    /// Object masks: margin around the labelled box when testing back-projected pixels (m).
    pub mask_box_margin_m: f64,
    /// Object masks: pixels lower than this above the box bottom are ground, not object (m).
    pub mask_ground_clearance_m: f64,
    /// Edge rectification (paper eq. 1–2): LiDAR neighbours per anchor.
    pub n_nb: usize,
    /// Edge rectification: dilation of the outlier mask (px).
    pub outlier_dilation_px: u32,
    /// Object meshes: largest depth difference inside one triangle of neighbouring source
    /// pixels, relative to the nearest (a larger one is a depth discontinuity).
    pub mesh_max_depth_step: f64,
    /// Object models: mask pixels within this many pixels of the mask edge take the depth of
    /// the nearest interior pixel (0 = off).
    pub edge_clean_px: u32,
    /// Object models: mask pixels within this many pixels of the mask edge take the colour of
    /// the nearest interior pixel (0 = off).
    pub edge_colour_px: u32,
    /// Quality filter: objects farther than this from the ego are not kept (m).
    pub max_object_depth_m: f64,
    /// Quality filter: A'_box / A_box (share of the projected box inside the image).
    pub min_truncation: f64,
    /// Quality filter: A_seg / A'_box for vehicles.
    pub min_occlusion_vehicle: f64,
    /// Quality filter: A_seg / A'_box for pedestrians and cyclists.
    pub min_occlusion_vru: f64,
    /// Quality filter: largest share of the box's projection (over every camera) that nearer
    /// surfaces may hide; a model of a partly hidden object lacks what was hidden.
    pub max_hidden_share: f64,
    /// Quality filter: minimum points in a fused object model.
    pub min_object_points: usize,
    /// JPEG quality of stored rectified images.
    pub jpeg_quality: u8,
    /// Sparse supervision: share of segments kept fully annotated (0–100).
    pub sparse_full_percent: f64,
    /// Empty scenes from other frames: the pixels behind removed objects are looked up in the
    /// static scenes of up to this many frames before and after (0: inpaint only) ...
    pub fill_history_frames: usize,
    /// ... every this-many-th of them, nearest first.
    pub fill_history_stride: usize,
    /// Another frame's surface point must reproject within this distance of the pixel it
    /// fills (px at the working resolution).
    pub fill_max_reprojection_px: f64,
    /// Folders with results computed elsewhere (`<dir>/<segment>/<frame:06>_<CAMERA>.png`).
    #[serde(default)]
    pub import: ImportDirs,
}

/// Doors for imported results; each is optional.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImportDirs {
    /// Dense depth, uint16 PNG of metres × 256, at the working resolution.
    pub depth: Option<PathBuf>,
    /// Object masks, uint16 PNG: 0 background, k = the frame's k-th laser label (1-based).
    pub masks: Option<PathBuf>,
    /// Inpainted (object-free) RGB images, PNG or JPEG, at the working resolution.
    pub inpainted: Option<PathBuf>,
}

impl Default for BuildConfig {
    fn default() -> Self {
        Self {
            working_width_px: 800,
            max_depth_m: 100.0,
            dilation_radius_px: 3,
            hole_fill_radius_px: 7,
            mask_box_margin_m: 0.15,
            mask_ground_clearance_m: 0.04,
            n_nb: 5,
            outlier_dilation_px: 3,
            mesh_max_depth_step: 0.05,
            edge_clean_px: 0,
            edge_colour_px: 1,
            max_object_depth_m: 50.0,
            min_truncation: 0.9,
            min_occlusion_vehicle: 0.5,
            min_occlusion_vru: 0.3,
            max_hidden_share: 0.1,
            min_object_points: 200,
            jpeg_quality: 90,
            sparse_full_percent: 10.0,
            fill_history_frames: 9,
            fill_history_stride: 1,
            fill_max_reprojection_px: 1.0,
            import: ImportDirs::default(),
        }
    }
}

impl BuildConfig {
    /// Check every value; the message names the key.
    pub fn validate(&self) -> Result<(), String> {
        let checks: [(bool, &str); 19] = [
            ((64..=4096).contains(&self.working_width_px), "build.working_width_px must be in 64..=4096"),
            (self.max_depth_m > 1.0 && self.max_depth_m < 1000.0, "build.max_depth_m must be in (1, 1000)"),
            ((1..=15).contains(&self.dilation_radius_px), "build.dilation_radius_px must be in 1..=15"),
            ((1..=50).contains(&self.hole_fill_radius_px), "build.hole_fill_radius_px must be in 1..=50"),
            ((0.0..1.0).contains(&self.mask_box_margin_m), "build.mask_box_margin_m must be in [0, 1)"),
            (
                (0.0..1.0).contains(&self.mask_ground_clearance_m),
                "build.mask_ground_clearance_m must be in [0, 1)",
            ),
            ((1..=50).contains(&self.n_nb), "build.n_nb must be in 1..=50"),
            (self.max_object_depth_m > 0.0, "build.max_object_depth_m must be positive"),
            (
                self.mesh_max_depth_step > 0.0 && self.mesh_max_depth_step <= 1.0,
                "build.mesh_max_depth_step must be in (0, 1]",
            ),
            (self.edge_clean_px <= 10, "build.edge_clean_px must be in 0..=10"),
            (self.edge_colour_px <= 10, "build.edge_colour_px must be in 0..=10"),
            ((0.0..=1.0).contains(&self.max_hidden_share), "build.max_hidden_share must be in [0, 1]"),
            ((0.0..=1.0).contains(&self.min_truncation), "build.min_truncation must be in [0, 1]"),
            (
                (0.0..=1.0).contains(&self.min_occlusion_vehicle)
                    && (0.0..=1.0).contains(&self.min_occlusion_vru),
                "build.min_occlusion_* must be in [0, 1]",
            ),
            ((1..=100).contains(&self.jpeg_quality), "build.jpeg_quality must be in 1..=100"),
            (
                (0.0..=100.0).contains(&self.sparse_full_percent),
                "build.sparse_full_percent must be in [0, 100]",
            ),
            (self.fill_history_frames <= 100, "build.fill_history_frames must be in 0..=100"),
            ((1..=100).contains(&self.fill_history_stride), "build.fill_history_stride must be in 1..=100"),
            (
                self.fill_max_reprojection_px > 0.0 && self.fill_max_reprojection_px <= 10.0,
                "build.fill_max_reprojection_px must be in (0, 10]",
            ),
        ];
        match checks.iter().find(|(ok, _)| !ok) {
            Some((_, msg)) => Err((*msg).to_string()),
            None => Ok(()),
        }
    }
}
