//! The evaluation result, its table and its JSON.

use std::fmt::Write as _;

use serde::{Serialize, Serializer};

use crate::algo::np_mean;
use crate::boxes::DetectionClass;
use crate::config::{
    ClassRange, DIST_THRESHOLDS_M, DistanceBand, MIN_PRECISION, MIN_RECALL, TP_THRESHOLD_INDEX,
};

/// The 101-point curves of one class (for plots).
#[derive(Debug, Clone, PartialEq)]
pub struct ClassCurves {
    /// Precision on the recall grid, one curve per threshold of [`DIST_THRESHOLDS_M`].
    pub precision: Vec<Vec<f64>>,
    /// Confidence on the recall grid, one curve per threshold.
    pub confidence: Vec<Vec<f64>>,
    /// Cumulative-mean translation error (m) on the recall grid, at 2 m.
    pub trans_err: Vec<f64>,
    /// Cumulative-mean scale error (1 − IoU) on the recall grid, at 2 m.
    pub scale_err: Vec<f64>,
    /// Cumulative-mean orientation error (rad) on the recall grid, at 2 m.
    pub orient_err: Vec<f64>,
}

/// Metrics of one class.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassResult {
    /// The class.
    pub class: DetectionClass,
    /// GT boxes scored (after filters).
    pub num_gt: usize,
    /// Predictions scored (after the range filter).
    pub num_pred: usize,
    /// AP at 0.5, 1, 2 and 4 m.
    pub ap_by_threshold: [f64; 4],
    /// Mean of `ap_by_threshold`.
    pub ap: f64,
    /// Average translation error, metres (1 when not computable).
    pub ate: f64,
    /// Average scale error, 1 − IoU.
    pub ase: f64,
    /// Average orientation error, radians.
    pub aoe: f64,
    /// Curves, when the config asked for them.
    pub curves: Option<ClassCurves>,
}

/// Per-class metrics and their combination.
#[derive(Debug, Clone, PartialEq)]
pub struct Scores {
    /// Mean AP over classes.
    pub map: f64,
    /// Mean ATE over classes, metres.
    pub mate: f64,
    /// Mean ASE over classes.
    pub mase: f64,
    /// Mean AOE over classes, radians.
    pub maoe: f64,
    /// (3·mAP + Σ max(0, 1 − mTP)) / 6.
    pub nds_star: f64,
    /// One entry per class, in [`DetectionClass::ALL`] order.
    pub classes: Vec<ClassResult>,
}

impl Scores {
    /// Combines per-class results as the devkit does: means over classes, then the clip on the
    /// class means, then the weighted sum.
    pub fn combine(classes: Vec<ClassResult>) -> Self {
        let mean_of = |f: fn(&ClassResult) -> f64| {
            let v: Vec<f64> = classes.iter().map(f).collect();
            np_mean(&v)
        };
        let map = mean_of(|c| c.ap);
        let mate = mean_of(|c| c.ate);
        let mase = mean_of(|c| c.ase);
        let maoe = mean_of(|c| c.aoe);
        let tp_score = |m: f64| (1.0 - m).max(0.0);
        let nds_star = (3.0 * map + (tp_score(mate) + tp_score(mase) + tp_score(maoe))) / 6.0;
        Self { map, mate, mase, maoe, nds_star, classes }
    }

    /// The result of one class.
    pub fn class(&self, class: DetectionClass) -> Option<&ClassResult> {
        self.classes.iter().find(|c| c.class == class)
    }
}

/// Everything `ringaug eval` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalReport {
    /// All boxes in range.
    pub overall: Scores,
    /// The same restricted to each distance band (GT and predictions by their own distance).
    pub bands: Vec<(DistanceBand, Scores)>,
    /// Class ranges used.
    pub range: ClassRange,
    /// Minimum `num_pts` of scored GT (`None`: no points filter).
    pub min_num_pts: Option<i64>,
    /// Whether a camera-visibility filter was applied.
    pub visibility_filter: bool,
    /// Samples in the ground truth.
    pub num_samples: usize,
    /// GT boxes in the file (before filters).
    pub num_gt_boxes: usize,
    /// Predictions in the file (before filters).
    pub num_pred_boxes: usize,
}

/// A map serialised in the order given.
struct Ordered<V>(Vec<(String, V)>);

impl<V: Serialize> Serialize for Ordered<V> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(k, v)| (k, v)))
    }
}

#[derive(Serialize)]
struct ApByThreshold {
    #[serde(rename = "0.5")]
    t0_5: f64,
    #[serde(rename = "1.0")]
    t1_0: f64,
    #[serde(rename = "2.0")]
    t2_0: f64,
    #[serde(rename = "4.0")]
    t4_0: f64,
}

#[derive(Serialize)]
struct ClassJson {
    ap: f64,
    ap_by_threshold: ApByThreshold,
    ate: f64,
    ase: f64,
    aoe: f64,
    num_gt: usize,
    num_pred: usize,
}

#[derive(Serialize)]
struct ScoresJson {
    map: f64,
    mate: f64,
    mase: f64,
    maoe: f64,
    nds_star: f64,
    per_class: Ordered<ClassJson>,
}

#[derive(Serialize)]
struct ConfigJson {
    range_m: Ordered<f64>,
    min_num_pts: Option<i64>,
    visibility_filter: bool,
    dist_thresholds_m: [f64; 4],
    tp_threshold_m: f64,
    min_recall: f64,
    min_precision: f64,
}

#[derive(Serialize)]
struct ReportJson {
    map: f64,
    mate: f64,
    mase: f64,
    maoe: f64,
    nds_star: f64,
    per_class: Ordered<ClassJson>,
    distance_bands: Ordered<ScoresJson>,
    num_samples: usize,
    num_gt_boxes: usize,
    num_pred_boxes: usize,
    config: ConfigJson,
}

fn scores_json(s: &Scores) -> ScoresJson {
    ScoresJson {
        map: s.map,
        mate: s.mate,
        mase: s.mase,
        maoe: s.maoe,
        nds_star: s.nds_star,
        per_class: per_class_json(s),
    }
}

fn per_class_json(s: &Scores) -> Ordered<ClassJson> {
    Ordered(
        s.classes
            .iter()
            .map(|c| {
                let [a, b, d, e] = c.ap_by_threshold;
                (
                    c.class.name().to_owned(),
                    ClassJson {
                        ap: c.ap,
                        ap_by_threshold: ApByThreshold { t0_5: a, t1_0: b, t2_0: d, t4_0: e },
                        ate: c.ate,
                        ase: c.ase,
                        aoe: c.aoe,
                        num_gt: c.num_gt,
                        num_pred: c.num_pred,
                    },
                )
            })
            .collect(),
    )
}

impl EvalReport {
    /// The result of one band, by label (`0-30`, `30-50`, `50-inf`).
    pub fn band(&self, label: &str) -> Option<&Scores> {
        self.bands.iter().find(|(b, _)| b.label() == label).map(|(_, s)| s)
    }

    fn json_view(&self) -> ReportJson {
        let o = &self.overall;
        ReportJson {
            map: o.map,
            mate: o.mate,
            mase: o.mase,
            maoe: o.maoe,
            nds_star: o.nds_star,
            per_class: per_class_json(o),
            distance_bands: Ordered(self.bands.iter().map(|(b, s)| (b.label(), scores_json(s))).collect()),
            num_samples: self.num_samples,
            num_gt_boxes: self.num_gt_boxes,
            num_pred_boxes: self.num_pred_boxes,
            config: ConfigJson {
                range_m: Ordered(
                    DetectionClass::ALL.iter().map(|c| (c.name().to_owned(), self.range.get(*c))).collect(),
                ),
                min_num_pts: self.min_num_pts,
                visibility_filter: self.visibility_filter,
                dist_thresholds_m: DIST_THRESHOLDS_M,
                tp_threshold_m: DIST_THRESHOLDS_M[TP_THRESHOLD_INDEX],
                min_recall: MIN_RECALL,
                min_precision: MIN_PRECISION,
            },
        }
    }

    /// The report as one JSON object: `map`, `mate`, `mase`, `maoe`, `nds_star`, `per_class`
    /// (class → `ap`, `ap_by_threshold` {"0.5", "1.0", "2.0", "4.0"}, `ate`, `ase`, `aoe`,
    /// `num_gt`, `num_pred`), `distance_bands` (label → the same keys), counts and `config`.
    pub fn to_json_value(&self) -> serde_json::Value {
        // Plain structs of finite floats always serialise; NaN would become null.
        serde_json::to_value(self.json_view()).unwrap_or(serde_json::Value::Null)
    }

    /// [`EvalReport::to_json_value`] as pretty-printed text, keys in a stable order.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.json_view()).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// A readable table: the per-class terms, the totals, then the distance bands.
    pub fn to_table(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(
            t,
            "NDS* over {} samples ({} GT, {} predictions in the files); range {} m; min num_pts {}; camera filter {}",
            self.num_samples,
            self.num_gt_boxes,
            self.num_pred_boxes,
            self.range,
            self.min_num_pts.map_or_else(|| "off".to_owned(), |n| n.to_string()),
            if self.visibility_filter { "on" } else { "off" },
        );
        let _ = writeln!(t);
        let _ = writeln!(
            t,
            "{:<11} {:>6} {:>6}  {:>6} {:>6} {:>6} {:>6}  {:>6}  {:>6} {:>6} {:>6}",
            "class", "GT", "pred", "AP@0.5", "AP@1", "AP@2", "AP@4", "AP", "ATE", "ASE", "AOE"
        );
        for c in &self.overall.classes {
            let [a, b, d, e] = c.ap_by_threshold;
            let _ = writeln!(
                t,
                "{:<11} {:>6} {:>6}  {:>6.4} {:>6.4} {:>6.4} {:>6.4}  {:>6.4}  {:>6.4} {:>6.4} {:>6.4}",
                c.class.name(),
                c.num_gt,
                c.num_pred,
                a,
                b,
                d,
                e,
                c.ap,
                c.ate,
                c.ase,
                c.aoe
            );
        }
        let _ = writeln!(t);
        let _ =
            writeln!(t, "{:<11} {:>7} {:>7} {:>7} {:>7} {:>7}", "", "mAP", "mATE", "mASE", "mAOE", "NDS*");
        let row = |t: &mut String, name: &str, s: &Scores| {
            let _ = writeln!(
                t,
                "{:<11} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4}",
                name, s.map, s.mate, s.mase, s.maoe, s.nds_star
            );
        };
        row(&mut t, "all", &self.overall);
        for (b, s) in &self.bands {
            row(&mut t, &format!("{} m", b.label()), s);
        }
        let _ = writeln!(
            t,
            "\nATE in m, AOE in rad, ASE = 1 - IoU. NDS* = (3 mAP + sum of max(0, 1 - mTP)) / 6."
        );
        t
    }
}
