//! NDS* for Waymo five-camera 3D detection, term for term as the nuScenes devkit computes it.
//!
//! # What is scored
//!
//! NDS* is the nuScenes detection score without its velocity and attribute terms, over the
//! classes vehicle, pedestrian and cyclist:
//!
//! ```text
//! NDS* = (1/6) · [ 3·mAP + (1 − min(1, mATE)) + (1 − min(1, mASE)) + (1 − min(1, mAOE)) ]
//! ```
//!
//! * **AP** of a class at a threshold d ∈ {0.5, 1, 2, 4} m: predictions of the class over the whole
//!   data set are sorted by score (equal scores: the one later in the file first) and matched
//!   greedily to the nearest free GT of the same class and sample by BEV centre distance, a match
//!   needing distance **< d**. Precision is resampled onto 101 recall points; AP is the mean of
//!   `max(0, p − 0.1)` over recall 0.11..1, divided by 0.9. The class AP is the mean over the four
//!   thresholds, mAP the mean over classes.
//! * **TP errors**, from the matches at 2 m: ATE = BEV centre distance (m), ASE = 1 − IoU of the
//!   boxes aligned at one centre and heading (sizes compared axis by axis), AOE = smallest yaw
//!   difference (rad, in [0, π]). Each is the mean of its cumulative-mean curve over the recall
//!   points from 0.11 to the maximum recall reached; 1 if that is below 0.11.
//! * A class without GT (or without any match) scores AP 0 and TP errors 1 and still counts in the
//!   means. The clip `min(1, ·)` applies to the class **means**, not per class.
//!
//! The exact rules, with the traps (numpy's `interp` and `linspace`, tie order, strict
//! thresholds) are in `docs/nds.md`; `tools/nds_check.py` checks every term against
//! the devkit's own `accumulate`, `calc_ap` and `calc_tp` within 1e-9.
//!
//! # Inputs and frames
//!
//! Ground truth and predictions are files in the nuScenes detection results format,
//! `{"meta": {...}, "results": {sample_token: [box, ...]}}`, each box with `translation`
//! `[x, y, z]` (m), `size` `[w, l, h]` (m, nuScenes order: width, length, height), `rotation` a
//! unit quaternion `[w, x, y, z]`, `detection_name` (`vehicle`, `pedestrian`, `cyclist`),
//! `detection_score` (predictions) and optionally `num_pts` (GT: lidar points in the box).
//! Other fields (`velocity`, `attribute_name`, `ego_translation`) are ignored.
//!
//! **Boxes are in the vehicle frame of their sample** (Waymo's frame: +x forward, +y left, +z up,
//! origin at the rear axle), so a box's ego distance is simply `sqrt(x² + y²)` of its centre.
//! Yaw is the heading of the box's +x axis turned by the quaternion.
//!
//! Samples and boxes are kept in file order, since the devkit's tie order depends on it. Numbers
//! are parsed correctly rounded (serde_json `float_roundtrip`), as Python parses them: serde_json's
//! default fast path is off by an ulp now and then, enough to change a match at an exact threshold.
//! The BEV distance is rounded as numpy's `norm` rounds it on x86-64 (`fma(dy, dy, dx·dx)`), and
//! means use numpy's pairwise summation, so on the agreement check every term but AOE (numpy's
//! `arctan2` is its own SIMD code) is usually bit-identical to the devkit's.
//!
//! # Defaults and options ([`EvalConfig`])
//!
//! * **Range** 75 m for every class ([`DEFAULT_RANGE_M`]): boxes (GT and predictions) with ego
//!   distance ≥ the class range are dropped, as the devkit does with its 50/40/40 m. 75 m matches
//!   the common Waymo camera setups (mmdetection3d's five-camera config keeps x up to 75 m,
//!   BEVFormer ±74.88 m) and leaves the paper's 50 m+ band populated. Per class:
//!   `vehicle=75,pedestrian=50,cyclist=50`.
//! * **Points filter**: GT whose `num_pts` is known and below `min_num_pts` (default 1, the
//!   devkit's "drop GT with zero points") are not scored; GT without `num_pts` are kept;
//!   predictions are never dropped by it.
//! * **Camera visibility**: an optional [`Visibility`] judged on GT box centres; GT that no camera
//!   sees are not scored (Waymo's five cameras see about 230°). Predictions are not filtered.
//!   [`AzimuthFov`] is a simple built-in one (camera yaw and HFOV, from a rig JSON).
//! * **Distance bands** 0–30, 30–50 and 50+ m, as in the paper's Waymo tables: the whole
//!   evaluation is repeated with GT and predictions each restricted, by their own ego distance,
//!   to `[min, max)` of the band (inside the range).
//!
//! Differences from the devkit's `DetectionEval` pipeline, all on invalid or unusual inputs:
//! a prediction sample missing from the GT is an error (the devkit asserts equal sample sets; a GT
//! sample missing from the predictions counts as a sample without predictions here); negative
//! scores and non-positive sizes are rejected up front (the devkit fails on them later); there is
//! no bike-rack filter (Waymo has no such annotation).
//!
//! # Example
//!
//! ```no_run
//! use ringaug_eval::{EvalConfig, evaluate, load_gt, load_pred};
//! # fn main() -> Result<(), ringaug_eval::EvalError> {
//! let gt = load_gt("gt.json")?;
//! let pred = load_pred("pred.json")?;
//! let report = evaluate(&gt, &pred, &EvalConfig::default())?;
//! println!("{}", report.to_table());
//! println!("NDS* = {:.4}", report.overall.nds_star);
//! # Ok(()) }
//! ```

pub mod algo;
mod boxes;
mod config;
mod error;
mod evaluate;
mod plot;
mod report;
mod visibility;

pub use boxes::{
    BoxKind, BoxSet, DetBox, DetectionClass, MAX_BOXES_PER_SAMPLE, QUATERNION_NORM_TOLERANCE, Sample,
    load_gt, load_gt_pred, load_pred, parse_str,
};
pub use config::{
    ClassRange, DEFAULT_RANGE_M, DIST_THRESHOLDS_M, DistanceBand, EvalConfig, MIN_PRECISION, MIN_RECALL,
    TP_THRESHOLD_INDEX, default_bands,
};
pub use error::{BoxProblem, EvalError};
pub use evaluate::evaluate;
pub use plot::write_plots;
pub use report::{ClassCurves, ClassResult, EvalReport, Scores};
pub use visibility::{AzimuthFov, CameraFov, Visibility};
