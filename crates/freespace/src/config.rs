//! Settings of the ground fit (`[ground]`) and of the freespace map (`[freespace]`).

use serde::{Deserialize, Serialize};

/// A setting out of its allowed range. The message names the key, the value and the range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{table}.{key}: {message}")]
pub struct ConfigError {
    /// `"freespace"` or `"ground"`.
    pub table: &'static str,
    /// The key at fault.
    pub key: &'static str,
    /// What is wrong, with the value read.
    pub message: String,
}

fn check(table: &'static str, key: &'static str, ok: bool, message: String) -> Result<(), ConfigError> {
    if ok { Ok(()) } else { Err(ConfigError { table, key, message }) }
}

fn finite_in(table: &'static str, key: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    check(table, key, v.is_finite() && v >= lo && v <= hi, format!("must be in [{lo}, {hi}], got {v}"))
}

/// What the footprint of a labelled movable object counts as.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FootprintMode {
    /// Ground (valid): the map of the *empty* scene, where the objects are removed (default).
    #[default]
    Ground,
    /// An obstacle (invalid): the map of the *raw* scene, with the objects still in it.
    Occupied,
}

/// `[freespace]`: grid, thresholds and completion. Every field is required in TOML (no
/// silent defaults); [`FreespaceConfig::default`] holds the paper's Waymo-Ring values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreespaceConfig {
    /// Cells per side of the square grid (even; 256).
    pub cells: usize,
    /// Cell side (m; the paper's r_fs = 0.4).
    pub cell_m: f64,
    /// Angle bins of the polar completion over the full 360° (720 = 0.5°).
    pub angle_bins: usize,
    /// Radial step of the polar completion (m; at most `cell_m`).
    pub radial_step_m: f64,
    /// A point within this height of the ground plane is a ground return (m).
    pub ground_tolerance_m: f64,
    /// Lowest height above the ground of an obstacle return (m).
    pub obstacle_min_height_m: f64,
    /// Highest height above the ground of an obstacle return (m).
    pub obstacle_max_height_m: f64,
    /// Returns between `obstacle_max_height_m` and this height (m) make a cell an obstacle only
    /// when it has no ground return: the upper part of a wall whose foot a vehicle hides, not a
    /// canopy above seen ground. Higher returns are ignored.
    pub overhang_max_height_m: f64,
    /// Ground returns a cell needs to be observed ground.
    pub min_ground_points: u32,
    /// Obstacle returns a cell needs to be an observed obstacle.
    pub min_obstacle_points: u32,
    /// Points within this distance of a labelled movable box belong to the object (m).
    pub box_margin_m: f64,
    /// What labelled movable footprints count as.
    pub footprints: FootprintMode,
    /// Observed obstacles grow by this many cells (Chebyshev) before completion.
    pub obstacle_dilation_cells: u32,
    /// Completion carries free ground at most this far (m) past the last observation along a
    /// ray; farther unseen cells are invalid.
    pub max_fill_gap_m: f64,
    /// Completion carries the state from before a movable footprint at most this far (m) into
    /// the object's LiDAR shadow.
    pub max_shadow_fill_m: f64,
    /// ... and at most this fraction of the range of that last observation (LiDAR rings are
    /// dense near the sensor, so a long gap close by means something hid the ground).
    pub max_fill_gap_ratio: f64,
    /// Multi-frame evidence: a frame's map also takes the static returns (outside every
    /// movable box of their own frame) of the frames up to this many before and after it in
    /// the segment; 0 builds each map from its own frame alone.
    pub history_frames: usize,
    /// ... of every this-many-th of those frames (1 = all; consecutive frames at 10 Hz see
    /// nearly the same ground).
    pub history_stride: usize,
    /// ... and only of frames at most this far apart in time (s): a gap in the sequence or a
    /// long stop does not bring in stale evidence.
    pub history_max_age_s: f64,
}

impl Default for FreespaceConfig {
    fn default() -> Self {
        Self {
            cells: 256,
            cell_m: 0.4,
            angle_bins: 720,
            radial_step_m: 0.2,
            ground_tolerance_m: 0.15,
            obstacle_min_height_m: 0.25,
            obstacle_max_height_m: 2.5,
            overhang_max_height_m: 6.0,
            min_ground_points: 1,
            min_obstacle_points: 1,
            box_margin_m: 0.25,
            footprints: FootprintMode::Ground,
            obstacle_dilation_cells: 1,
            max_fill_gap_m: 12.0,
            max_fill_gap_ratio: 0.25,
            max_shadow_fill_m: 4.0,
            history_frames: 30,
            history_stride: 3,
            history_max_age_s: 3.5,
        }
    }
}

impl FreespaceConfig {
    /// Check every value; the error names the first key at fault.
    pub fn validate(&self) -> Result<(), ConfigError> {
        const T: &str = "freespace";
        check(
            T,
            "cells",
            (2..=4096).contains(&self.cells) && self.cells.is_multiple_of(2),
            format!("must be even and in 2..=4096, got {}", self.cells),
        )?;
        finite_in(T, "cell_m", self.cell_m, 1e-3, 10.0)?;
        check(
            T,
            "angle_bins",
            (8..=65_536).contains(&self.angle_bins),
            format!("must be in 8..=65536, got {}", self.angle_bins),
        )?;
        finite_in(T, "radial_step_m", self.radial_step_m, self.cell_m / 16.0, self.cell_m)?;
        finite_in(T, "ground_tolerance_m", self.ground_tolerance_m, 0.0, 2.0)?;
        finite_in(T, "obstacle_min_height_m", self.obstacle_min_height_m, 0.0, 10.0)?;
        check(
            T,
            "obstacle_min_height_m",
            self.obstacle_min_height_m > self.ground_tolerance_m,
            format!(
                "must be above ground_tolerance_m ({}), got {}",
                self.ground_tolerance_m, self.obstacle_min_height_m
            ),
        )?;
        finite_in(T, "obstacle_max_height_m", self.obstacle_max_height_m, 0.0, 100.0)?;
        check(
            T,
            "obstacle_max_height_m",
            self.obstacle_max_height_m > self.obstacle_min_height_m,
            format!(
                "must be above obstacle_min_height_m ({}), got {}",
                self.obstacle_min_height_m, self.obstacle_max_height_m
            ),
        )?;
        check(
            T,
            "overhang_max_height_m",
            self.overhang_max_height_m.is_finite()
                && self.overhang_max_height_m >= self.obstacle_max_height_m,
            format!(
                "must be at least obstacle_max_height_m ({}), got {}",
                self.obstacle_max_height_m, self.overhang_max_height_m
            ),
        )?;
        for (key, v) in
            [("min_ground_points", self.min_ground_points), ("min_obstacle_points", self.min_obstacle_points)]
        {
            check(T, key, (1..=255).contains(&v), format!("must be in 1..=255, got {v}"))?;
        }
        finite_in(T, "box_margin_m", self.box_margin_m, 0.0, 5.0)?;
        check(
            T,
            "obstacle_dilation_cells",
            self.obstacle_dilation_cells <= 16,
            format!("must be in 0..=16, got {}", self.obstacle_dilation_cells),
        )?;
        finite_in(T, "max_fill_gap_m", self.max_fill_gap_m, 0.0, 1000.0)?;
        finite_in(T, "max_shadow_fill_m", self.max_shadow_fill_m, 0.0, 1000.0)?;
        finite_in(T, "max_fill_gap_ratio", self.max_fill_gap_ratio, 0.0, 10.0)?;
        check(
            T,
            "history_frames",
            self.history_frames <= 200,
            format!("must be in 0..=200, got {}", self.history_frames),
        )?;
        check(
            T,
            "history_stride",
            (1..=200).contains(&self.history_stride),
            format!("must be in 1..=200, got {}", self.history_stride),
        )?;
        finite_in(T, "history_max_age_s", self.history_max_age_s, 0.0, 60.0)?;
        Ok(())
    }

    /// Half the side of the grid (m): 51.2 for 256 cells of 0.4 m.
    pub fn half_extent_m(&self) -> f64 {
        self.cells as f64 * self.cell_m / 2.0
    }
}

/// `[ground]`: the RANSAC ground-plane fit on LiDAR points in the vehicle frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundConfig {
    /// Seed of the fit's own PRNG: the same points and seed give the same plane.
    pub seed: u64,
    /// RANSAC hypotheses (3-point samples).
    pub iterations: u32,
    /// A point within this distance of a plane supports it (m).
    pub inlier_threshold_m: f64,
    /// At most this many input points are examined (an even stride over them): a plane needs
    /// far fewer points than a frame holds.
    pub max_examined_points: usize,
    /// Candidates have |z| at most this in the vehicle frame (m; z = 0 is about road level).
    pub candidate_max_abs_z_m: f64,
    /// Candidates lie at least this far from the vehicle origin in x–y (m).
    pub candidate_min_range_m: f64,
    /// Candidates lie at most this far from the vehicle origin in x–y (m).
    pub candidate_max_range_m: f64,
    /// At most this many candidates (an even stride over them) are scored per hypothesis.
    pub max_candidates: usize,
    /// Points within this distance of a labelled box are not candidates (m).
    pub box_margin_m: f64,
    /// Largest angle between the plane's normal and the vehicle's +z (degrees).
    pub max_tilt_deg: f64,
    /// Largest |d| (height of the vehicle origin above the plane, m).
    pub max_offset_m: f64,
    /// Fewest inliers of an accepted plane (else the flat fallback).
    pub min_inliers: usize,
    /// Least-squares refinements on the inliers (each re-selects the inliers).
    pub refine_rounds: u32,
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            seed: 0x6772_6f75_6e64,
            iterations: 128,
            inlier_threshold_m: 0.08,
            max_examined_points: 32_768,
            candidate_max_abs_z_m: 0.6,
            candidate_min_range_m: 3.0,
            candidate_max_range_m: 40.0,
            max_candidates: 4096,
            box_margin_m: 0.3,
            max_tilt_deg: 8.0,
            max_offset_m: 0.6,
            min_inliers: 100,
            refine_rounds: 2,
        }
    }
}

impl GroundConfig {
    /// Check every value; the error names the first key at fault.
    pub fn validate(&self) -> Result<(), ConfigError> {
        const T: &str = "ground";
        check(
            T,
            "iterations",
            (1..=100_000).contains(&self.iterations),
            format!("must be in 1..=100000, got {}", self.iterations),
        )?;
        finite_in(T, "inlier_threshold_m", self.inlier_threshold_m, 1e-4, 2.0)?;
        check(
            T,
            "max_examined_points",
            (100..=100_000_000).contains(&self.max_examined_points),
            format!("must be in 100..=100000000, got {}", self.max_examined_points),
        )?;
        finite_in(T, "candidate_max_abs_z_m", self.candidate_max_abs_z_m, 1e-3, 10.0)?;
        finite_in(T, "candidate_min_range_m", self.candidate_min_range_m, 0.0, 1000.0)?;
        finite_in(T, "candidate_max_range_m", self.candidate_max_range_m, 0.0, 1000.0)?;
        check(
            T,
            "candidate_max_range_m",
            self.candidate_max_range_m > self.candidate_min_range_m,
            format!(
                "must be above candidate_min_range_m ({}), got {}",
                self.candidate_min_range_m, self.candidate_max_range_m
            ),
        )?;
        check(
            T,
            "max_candidates",
            (3..=10_000_000).contains(&self.max_candidates),
            format!("must be in 3..=10000000, got {}", self.max_candidates),
        )?;
        finite_in(T, "box_margin_m", self.box_margin_m, 0.0, 5.0)?;
        finite_in(T, "max_tilt_deg", self.max_tilt_deg, 0.01, 45.0)?;
        finite_in(T, "max_offset_m", self.max_offset_m, 0.0, 10.0)?;
        check(
            T,
            "min_inliers",
            self.min_inliers >= 3,
            format!("must be at least 3, got {}", self.min_inliers),
        )?;
        check(
            T,
            "refine_rounds",
            self.refine_rounds <= 10,
            format!("must be in 0..=10, got {}", self.refine_rounds),
        )?;
        Ok(())
    }
}
