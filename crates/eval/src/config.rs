//! Evaluation settings: the devkit's fixed constants and our options.

use std::fmt;
use std::sync::Arc;

use crate::boxes::DetectionClass;
use crate::error::EvalError;
use crate::visibility::Visibility;

/// Matching thresholds on the BEV centre distance, metres (devkit `dist_ths`).
pub const DIST_THRESHOLDS_M: [f64; 4] = [0.5, 1.0, 2.0, 4.0];
/// Index in [`DIST_THRESHOLDS_M`] of the threshold whose matches feed the TP errors (2 m).
pub const TP_THRESHOLD_INDEX: usize = 2;
/// Recall at or below which AP and TP errors ignore the curve (devkit `min_recall`).
pub const MIN_RECALL: f64 = 0.1;
/// Precision below which AP counts zero (devkit `min_precision`).
pub const MIN_PRECISION: f64 = 0.1;
/// Default class range, metres, for every class (see the crate docs for why).
pub const DEFAULT_RANGE_M: f64 = 75.0;

/// Maximum ego distance per class, metres; boxes at or beyond it are dropped (GT and predictions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassRange {
    /// Indexed by [`DetectionClass::index`].
    pub range_m: [f64; 3],
}

impl Default for ClassRange {
    fn default() -> Self {
        Self { range_m: [DEFAULT_RANGE_M; 3] }
    }
}

impl ClassRange {
    /// The range of one class.
    pub fn get(&self, class: DetectionClass) -> f64 {
        self.range_m[class.index()]
    }

    /// Parses `75` (all classes) or `vehicle=75,pedestrian=50,cyclist=50` (classes not named keep
    /// the default of 75 m).
    pub fn parse(spec: &str) -> Result<Self, EvalError> {
        let bad = |why: String| EvalError::Config(format!("--range {spec:?}: {why}"));
        let positive = |s: &str| -> Result<f64, EvalError> {
            let v: f64 = s.trim().parse().map_err(|_| bad(format!("{s:?} is not a number")))?;
            if v.is_nan() || v <= 0.0 {
                return Err(bad(format!("{s:?} must be positive")));
            }
            Ok(v)
        };
        let spec_t = spec.trim();
        if !spec_t.contains('=') {
            return Ok(Self { range_m: [positive(spec_t)?; 3] });
        }
        let mut out = Self::default();
        for part in spec_t.split(',').filter(|p| !p.trim().is_empty()) {
            let (name, value) =
                part.split_once('=').ok_or_else(|| bad(format!("{part:?} is not class=metres")))?;
            let class = DetectionClass::from_name(name.trim()).ok_or_else(|| {
                bad(format!("unknown class {:?} (vehicle, pedestrian, cyclist)", name.trim()))
            })?;
            out.range_m[class.index()] = positive(value)?;
        }
        Ok(out)
    }
}

impl fmt::Display for ClassRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [v, p, c] = self.range_m;
        write!(f, "vehicle={v},pedestrian={p},cyclist={c}")
    }
}

/// A distance band `[min_m, max_m)` on the ego distance; `max_m` may be infinite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceBand {
    /// Inclusive lower edge, metres.
    pub min_m: f64,
    /// Exclusive upper edge, metres.
    pub max_m: f64,
}

impl DistanceBand {
    /// Whether a distance falls in the band.
    pub fn contains(&self, d_m: f64) -> bool {
        d_m >= self.min_m && d_m < self.max_m
    }

    /// Label such as `0-30` or `50-inf`.
    pub fn label(&self) -> String {
        if self.max_m.is_infinite() {
            format!("{}-inf", self.min_m)
        } else {
            format!("{}-{}", self.min_m, self.max_m)
        }
    }
}

/// The paper's Waymo bands: 0–30, 30–50 and 50+ m.
pub fn default_bands() -> Vec<DistanceBand> {
    vec![
        DistanceBand { min_m: 0.0, max_m: 30.0 },
        DistanceBand { min_m: 30.0, max_m: 50.0 },
        DistanceBand { min_m: 50.0, max_m: f64::INFINITY },
    ]
}

/// Everything that can be chosen about an evaluation.
#[derive(Clone)]
pub struct EvalConfig {
    /// Class ranges (default 75 m for all classes).
    pub range: ClassRange,
    /// Drop GT boxes whose known `num_pts` is below this; GT without `num_pts` are kept.
    /// Default `Some(1)`: the devkit's rule (GT with zero points are not scored). `None` or
    /// `Some(0)` keeps every GT box.
    pub min_num_pts: Option<i64>,
    /// Camera-visibility filter applied to GT centres; `None` scores all GT in range.
    pub visibility: Option<Arc<dyn Visibility>>,
    /// Distance bands reported beside the overall numbers (default [`default_bands`]).
    pub bands: Vec<DistanceBand>,
    /// Keep the 101-point curves in the report (needed for plots; small).
    pub keep_curves: bool,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            range: ClassRange::default(),
            min_num_pts: Some(1),
            visibility: None,
            bands: default_bands(),
            keep_curves: true,
        }
    }
}

impl fmt::Debug for EvalConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("EvalConfig")
            .field("range", &self.range)
            .field("min_num_pts", &self.min_num_pts)
            .field("visibility", &self.visibility.as_ref().map(|_| "<dyn Visibility>"))
            .field("bands", &self.bands)
            .field("keep_curves", &self.keep_curves)
            .finish()
    }
}
