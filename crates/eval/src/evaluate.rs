//! Filtering, per-class preparation and the combination into NDS*.

use std::collections::HashMap;

use crate::algo::{ClassData, MetricData, accumulate, np_mean};
use crate::boxes::{BoxSet, DetBox, DetectionClass};
use crate::config::{DIST_THRESHOLDS_M, DistanceBand, EvalConfig, TP_THRESHOLD_INDEX};
use crate::error::EvalError;
use crate::report::{ClassCurves, ClassResult, EvalReport, Scores};

/// A box reduced to what matching needs, with its ego distance.
#[derive(Debug, Clone, Copy)]
struct Slim {
    xy: [f64; 2],
    size: [f64; 3],
    yaw: f64,
    score: f64,
    dist_m: f64,
}

impl Slim {
    fn new(b: &DetBox) -> Self {
        Self {
            xy: [b.translation[0], b.translation[1]],
            size: b.size,
            yaw: b.yaw_rad(),
            score: b.score.unwrap_or(-1.0),
            dist_m: b.ego_dist_m(),
        }
    }
}

/// Boxes that passed the range, points and visibility filters, per class.
struct Prepared {
    /// `gt[class][sample]`: GT of that class in that GT sample, file order.
    gt: Vec<Vec<Vec<Slim>>>,
    /// `pred[class]`: (GT sample index, box) in concatenation order (prediction file order).
    pred: Vec<Vec<(u32, Slim)>>,
}

fn prepare(gt: &BoxSet, pred: &BoxSet, cfg: &EvalConfig) -> Result<Prepared, EvalError> {
    let index: HashMap<&str, usize> =
        gt.samples.iter().enumerate().map(|(i, s)| (s.token.as_str(), i)).collect();
    let n_samples = gt.samples.len();
    let mut g: Vec<Vec<Vec<Slim>>> = (0..3).map(|_| vec![Vec::new(); n_samples]).collect();
    for (si, s) in gt.samples.iter().enumerate() {
        for b in &s.boxes {
            let slim = Slim::new(b);
            if slim.dist_m >= cfg.range.get(b.class) {
                continue;
            }
            if let (Some(min), Some(n)) = (cfg.min_num_pts, b.num_pts)
                && n < min
            {
                continue;
            }
            if let Some(v) = &cfg.visibility
                && !v.sees(b.translation)
            {
                continue;
            }
            g[b.class.index()][si].push(slim);
        }
    }
    let mut p: Vec<Vec<(u32, Slim)>> = vec![Vec::new(); 3];
    for s in &pred.samples {
        let Some(&si) = index.get(s.token.as_str()) else {
            return Err(EvalError::UnknownSample {
                file: pred.file.clone(),
                gt_file: gt.file.clone(),
                sample: s.token.clone(),
                count: s.boxes.len(),
            });
        };
        for b in &s.boxes {
            let slim = Slim::new(b);
            if slim.dist_m < cfg.range.get(b.class) {
                p[b.class.index()].push((si as u32, slim));
            }
        }
    }
    Ok(Prepared { gt: g, pred: p })
}

/// Builds the matching input of one class restricted to a band (or everything when `None`).
fn class_data(prep: &Prepared, class: usize, band: Option<DistanceBand>) -> ClassData {
    let keep = |d: f64| band.is_none_or(|b| b.contains(d));
    let gts = &prep.gt[class];
    let mut cd = ClassData { gt_start: Vec::with_capacity(gts.len() + 1), ..ClassData::default() };
    cd.gt_start.push(0);
    for sample in gts {
        for b in sample.iter().filter(|b| keep(b.dist_m)) {
            cd.gt_xy.push(b.xy);
            cd.gt_size.push(b.size);
            cd.gt_yaw.push(b.yaw);
        }
        cd.gt_start.push(cd.gt_xy.len());
    }
    let preds: Vec<&(u32, Slim)> = prep.pred[class].iter().filter(|(_, b)| keep(b.dist_m)).collect();
    // The devkit sorts (score, index) pairs ascending and walks them backwards: highest score
    // first, and among equal scores the later prediction first. Scores are finite (validated).
    let mut order: Vec<(f64, u32)> = preds
        .iter()
        .enumerate()
        .map(|(i, (_, b))| (b.score + 0.0, i as u32)) // -0 sorts as 0, as in Python
        .collect();
    order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)));
    let n = order.len();
    cd.pred_sample.reserve(n);
    cd.pred_xy.reserve(n);
    cd.pred_size.reserve(n);
    cd.pred_yaw.reserve(n);
    cd.pred_score.reserve(n);
    for (_, i) in order {
        let (s, b) = preds[i as usize];
        cd.pred_sample.push(*s);
        cd.pred_xy.push(b.xy);
        cd.pred_size.push(b.size);
        cd.pred_yaw.push(b.yaw);
        cd.pred_score.push(b.score);
    }
    cd.build_candidates(DIST_THRESHOLDS_M.iter().copied().fold(0.0, f64::max));
    cd
}

fn map_tasks<T: Send, R: Send>(items: Vec<T>, f: impl Fn(T) -> R + Sync + Send) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.into_par_iter().map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        items.into_iter().map(f).collect()
    }
}

fn score_one(prep: &Prepared, band: Option<DistanceBand>, keep_curves: bool) -> Scores {
    let classes: Vec<ClassResult> = map_tasks(DetectionClass::ALL.to_vec(), |class| {
        let cd = class_data(prep, class.index(), band);
        let mds: Vec<MetricData> = map_tasks((0..DIST_THRESHOLDS_M.len()).collect(), |t| {
            accumulate(&cd, DIST_THRESHOLDS_M[t], t == TP_THRESHOLD_INDEX)
        });
        let ap_by_threshold: [f64; 4] = std::array::from_fn(|t| mds[t].ap());
        let tp = &mds[TP_THRESHOLD_INDEX];
        ClassResult {
            class,
            num_gt: cd.npos(),
            num_pred: cd.num_pred(),
            ap: np_mean(&ap_by_threshold),
            ap_by_threshold,
            ate: tp.tp_error(&tp.trans_err),
            ase: tp.tp_error(&tp.scale_err),
            aoe: tp.tp_error(&tp.orient_err),
            curves: keep_curves.then(|| ClassCurves {
                precision: mds.iter().map(|m| m.precision.clone()).collect(),
                confidence: mds.iter().map(|m| m.confidence.clone()).collect(),
                trans_err: tp.trans_err.clone(),
                scale_err: tp.scale_err.clone(),
                orient_err: tp.orient_err.clone(),
            }),
        }
    });
    Scores::combine(classes)
}

/// Evaluates predictions against ground truth: overall and per distance band.
///
/// Errors when a prediction sample is not in the ground truth. GT samples missing from the
/// predictions count as samples with no predictions.
pub fn evaluate(gt: &BoxSet, pred: &BoxSet, cfg: &EvalConfig) -> Result<EvalReport, EvalError> {
    for b in &cfg.bands {
        if b.min_m.is_nan() || b.max_m.is_nan() || b.min_m < 0.0 || b.max_m <= b.min_m {
            return Err(EvalError::Config(format!(
                "distance band [{}, {}) is empty or invalid",
                b.min_m, b.max_m
            )));
        }
    }
    let prep = prepare(gt, pred, cfg)?;
    let mut jobs: Vec<Option<DistanceBand>> = vec![None];
    jobs.extend(cfg.bands.iter().copied().map(Some));
    let mut results = map_tasks(jobs, |band| score_one(&prep, band, cfg.keep_curves)).into_iter();
    let overall = results.next().unwrap_or_else(|| Scores::combine(Vec::new()));
    let bands = cfg.bands.iter().copied().zip(results).collect();
    Ok(EvalReport {
        overall,
        bands,
        range: cfg.range,
        min_num_pts: cfg.min_num_pts,
        visibility_filter: cfg.visibility.is_some(),
        num_samples: gt.samples.len(),
        num_gt_boxes: gt.num_boxes(),
        num_pred_boxes: pred.num_boxes(),
    })
}
