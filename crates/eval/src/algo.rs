//! The devkit's per-class algorithm: global sort, greedy matching, 101-point resampling, AP and
//! TP errors. Specified in `docs/nds.md` (#matching, #precision-recall-and-ap, #tp-errors).

use std::f64::consts::PI;

use crate::config::{MIN_PRECISION, MIN_RECALL};

/// Number of recall points (0, 0.01, ..., 1).
pub const NELEM: usize = 101;

/// The recall grid as numpy's `linspace(0, 1, 101)` makes it: `i * 0.01`, last exactly 1.
///
/// This is not `i / 100` in floating point (they differ at i = 35, 41, 47, ...), which matters when
/// a recall value lands exactly on a grid point.
pub fn recall_grid() -> [f64; NELEM] {
    let step = 1.0 / (NELEM - 1) as f64;
    let mut g = [0.0; NELEM];
    for (i, v) in g.iter_mut().enumerate() {
        *v = i as f64 * step + 0.0;
    }
    g[NELEM - 1] = 1.0;
    g
}

/// numpy `interp(x, xp, fp, left, right)` for one query, with numpy's exact rules: `j` is the last
/// index with `xp[j] <= x`; `x == xp[j]` returns `fp[j]`; otherwise `slope * (x - xp[j]) + fp[j]`.
/// `xp` must be non-decreasing; an empty `xp` or one of another length than `fp` gives NaN (numpy
/// raises).
pub fn np_interp(x: f64, xp: &[f64], fp: &[f64], left: f64, right: f64) -> f64 {
    let n = xp.len();
    if n == 0 || n != fp.len() || x.is_nan() {
        return f64::NAN;
    }
    if n == 1 {
        return if x < xp[0] {
            left
        } else if x > xp[0] {
            right
        } else {
            fp[0]
        };
    }
    if x > xp[n - 1] {
        return right;
    }
    if x < xp[0] {
        return left;
    }
    // Last index with xp[j] <= x (exists since x >= xp[0]).
    let j = xp.partition_point(|&v| v <= x) - 1;
    if j == n - 1 || xp[j] == x {
        return fp[j];
    }
    let slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    let mut r = slope * (x - xp[j]) + fp[j];
    if r.is_nan() {
        r = slope * (x - xp[j + 1]) + fp[j + 1];
        if r.is_nan() && fp[j] == fp[j + 1] {
            r = fp[j];
        }
    }
    r
}

/// numpy's pairwise summation kernel (`pairwise_sum_DOUBLE`).
fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        let mut res = 0.0;
        for &v in a {
            res += v;
        }
        res
    } else if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let mut i = 8;
        while i < n - (n % 8) {
            for k in 0..8 {
                r[k] += a[i + k];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        while i < n {
            res += a[i];
            i += 1;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

/// `np.mean` of a contiguous float64 array: numpy's pairwise sum over all elements (the
/// reduction starts from the identity 0), divided by the count. NaN when empty.
pub fn np_mean(a: &[f64]) -> f64 {
    if a.is_empty() {
        return f64::NAN;
    }
    pairwise_sum(a) / a.len() as f64
}

/// The 101-point curves of one (class, threshold): what the devkit calls `DetectionMetricData`,
/// less velocity and attribute.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricData {
    /// Precision at each recall grid point.
    pub precision: Vec<f64>,
    /// Score at each recall grid point (0 beyond the maximum recall).
    pub confidence: Vec<f64>,
    /// Cumulative-mean translation error (m) resampled onto the grid; only at the TP threshold.
    pub trans_err: Vec<f64>,
    /// Cumulative-mean scale error (1 − IoU) resampled onto the grid.
    pub scale_err: Vec<f64>,
    /// Cumulative-mean orientation error (rad) resampled onto the grid.
    pub orient_err: Vec<f64>,
}

impl MetricData {
    /// The devkit's "no predictions" data: precision and confidence 0, errors 1.
    pub fn no_predictions() -> Self {
        Self {
            precision: vec![0.0; NELEM],
            confidence: vec![0.0; NELEM],
            trans_err: vec![1.0; NELEM],
            scale_err: vec![1.0; NELEM],
            orient_err: vec![1.0; NELEM],
        }
    }

    /// Index of the maximum achieved recall: the last grid point with non-zero confidence (0 if
    /// none).
    pub fn max_recall_index(&self) -> usize {
        self.confidence.iter().rposition(|&c| c != 0.0).unwrap_or(0)
    }

    /// AP: mean over recall bins 0.11..=1 of `max(0, p − 0.1)`, divided by 0.9.
    pub fn ap(&self) -> f64 {
        let first = first_index();
        let clipped: Vec<f64> = self.precision[first..]
            .iter()
            .map(|&p| {
                let v = p - MIN_PRECISION;
                if v < 0.0 { 0.0 } else { v }
            })
            .collect();
        np_mean(&clipped) / (1.0 - MIN_PRECISION)
    }

    /// TP error: mean of a resampled error curve over bins 0.11..=max recall; 1 if max recall is
    /// below 0.11.
    pub fn tp_error(&self, curve: &[f64]) -> f64 {
        let first = first_index();
        let last = self.max_recall_index();
        if last < first { 1.0 } else { np_mean(&curve[first..=last]) }
    }
}

/// First grid index used by AP and TP errors: `round(100 * min_recall) + 1` = 11.
fn first_index() -> usize {
    (100.0 * MIN_RECALL).round() as usize + 1
}

/// One class, after filtering, ready for matching: GT grouped per sample and predictions in
/// processing order (score descending, later-in-file first among equal scores).
#[derive(Debug, Default, Clone)]
pub struct ClassData {
    /// GT of sample `s` are `gt_start[s]..gt_start[s + 1]`, in file order.
    pub gt_start: Vec<usize>,
    /// GT centre x, y (m).
    pub gt_xy: Vec<[f64; 2]>,
    /// GT size (w, l, h) in m.
    pub gt_size: Vec<[f64; 3]>,
    /// GT yaw (rad).
    pub gt_yaw: Vec<f64>,
    /// GT sample index of each prediction, in processing order.
    pub pred_sample: Vec<u32>,
    /// Prediction centre x, y (m), in processing order.
    pub pred_xy: Vec<[f64; 2]>,
    /// Prediction size (m), in processing order.
    pub pred_size: Vec<[f64; 3]>,
    /// Prediction yaw (rad), in processing order.
    pub pred_yaw: Vec<f64>,
    /// Prediction score, in processing order (non-increasing).
    pub pred_score: Vec<f64>,
    /// Match candidates of prediction `p` are `cand_start[p]..cand_start[p + 1]` (filled by
    /// [`ClassData::build_candidates`]).
    pub cand_start: Vec<usize>,
    /// Candidate GT index (into the GT arrays), in GT list order.
    pub cand_gt: Vec<usize>,
    /// Candidate BEV distance, metres.
    pub cand_dist_m: Vec<f64>,
    /// The `max_dist_th_m` the candidates were built for (0 when not built).
    pub cand_max_dist_m: f64,
}

impl ClassData {
    /// Number of GT boxes (the devkit's `npos`).
    pub fn npos(&self) -> usize {
        self.gt_xy.len()
    }

    /// Number of predictions.
    pub fn num_pred(&self) -> usize {
        self.pred_xy.len()
    }

    /// Lists, for every prediction, the GT of its sample closer than `max_dist_th_m` (the largest
    /// matching threshold), with their distances, in GT list order.
    ///
    /// Matching at a threshold d ≤ `max_dist_th_m` then only looks at candidates closer than d:
    /// the devkit takes the nearest free GT and accepts it only when it is closer than d, so a GT
    /// at d or farther can never be the match, and the order of the candidates keeps the devkit's
    /// "first in the GT list wins" among equal distances. Distances are computed once per pair
    /// instead of once per pair and threshold.
    pub fn build_candidates(&mut self, max_dist_th_m: f64) {
        self.cand_max_dist_m = max_dist_th_m;
        self.cand_start.clear();
        self.cand_gt.clear();
        self.cand_dist_m.clear();
        self.cand_start.push(0);
        for p in 0..self.num_pred() {
            let s = self.pred_sample[p] as usize;
            let pxy = self.pred_xy[p];
            for j in self.gt_start[s]..self.gt_start[s + 1] {
                let d = bev_dist(self.gt_xy[j], pxy);
                if d < max_dist_th_m {
                    self.cand_gt.push(j);
                    self.cand_dist_m.push(d);
                }
            }
            self.cand_start.push(self.cand_gt.len());
        }
    }
}

/// Per-match errors, in processing order.
#[derive(Debug, Default)]
struct MatchErrors {
    score: Vec<f64>,
    trans: Vec<f64>,
    scale: Vec<f64>,
    orient: Vec<f64>,
}

/// Smallest angle from `y` to `x` with a floored modulo, as the devkit's `angle_diff`.
fn angle_diff(x: f64, y: f64, period: f64) -> f64 {
    let mut diff = (x - y + period / 2.0).rem_euclid(period) - period / 2.0;
    if diff > PI {
        diff -= 2.0 * PI;
    }
    diff
}

/// 1 − IoU of two boxes aligned at one centre and orientation, axis by axis.
fn scale_err(gt: &[f64; 3], pred: &[f64; 3]) -> f64 {
    let inter = gt[0].min(pred[0]) * gt[1].min(pred[1]) * gt[2].min(pred[2]);
    let vg = gt[0] * gt[1] * gt[2];
    let vp = pred[0] * pred[1] * pred[2];
    1.0 - inter / (vg + vp - inter)
}

/// BEV centre distance as the devkit gets it: `np.linalg.norm(pred[:2] - gt[:2])`, whose dot
/// product (OpenBLAS `ddot` on x86-64) rounds as `fma(dy, dy, dx * dx)`. Checked bit for bit
/// against numpy 1.26; the plain `dx * dx + dy * dy` differs in the last bit for ~8% of pairs.
fn bev_dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    dy.mul_add(dy, dx * dx).sqrt()
}

/// Greedy matching at one threshold (at most the one given to
/// [`ClassData::build_candidates`]). Returns the TP flag of every prediction in processing order
/// and, when `with_errors`, the per-match errors.
fn greedy_match(cd: &ClassData, dist_th_m: f64, with_errors: bool) -> (Vec<bool>, MatchErrors) {
    let mut taken = vec![false; cd.npos()];
    let mut is_tp = Vec::with_capacity(cd.num_pred());
    let mut errs = MatchErrors::default();
    for p in 0..cd.num_pred() {
        let (a, b) = (cd.cand_start[p], cd.cand_start[p + 1]);
        let mut best = f64::INFINITY;
        let mut best_j = usize::MAX;
        for (&j, &d) in cd.cand_gt[a..b].iter().zip(&cd.cand_dist_m[a..b]) {
            if d < best && d < dist_th_m && !taken[j] {
                best = d;
                best_j = j;
            }
        }
        let hit = best < dist_th_m;
        is_tp.push(hit);
        if hit {
            taken[best_j] = true;
            if with_errors {
                errs.score.push(cd.pred_score[p]);
                errs.trans.push(best);
                errs.scale.push(scale_err(&cd.gt_size[best_j], &cd.pred_size[p]));
                errs.orient.push(angle_diff(cd.gt_yaw[best_j], cd.pred_yaw[p], 2.0 * PI).abs());
            }
        }
    }
    (is_tp, errs)
}

/// Cumulative mean with sequential sums (no NaN can occur in our errors).
fn cummean(x: &[f64]) -> Vec<f64> {
    let mut sum = 0.0;
    x.iter()
        .enumerate()
        .map(|(i, &v)| {
            sum += v;
            sum / (i + 1) as f64
        })
        .collect()
}

/// Resamples a per-match error series onto the 101 confidences, in score space.
fn resample_errors(match_conf_asc: &[f64], errors: &[f64], conf: &[f64]) -> Vec<f64> {
    let mut cm = cummean(errors);
    cm.reverse();
    let left = cm[0];
    let right = cm[cm.len() - 1];
    let mut out: Vec<f64> =
        conf.iter().rev().map(|&c| np_interp(c, match_conf_asc, &cm, left, right)).collect();
    out.reverse();
    out
}

/// The devkit's `accumulate` for one class and threshold. TP error curves are computed only
/// when `with_errors` (they are used only at 2 m); otherwise they are left as ones.
pub fn accumulate(cd: &ClassData, dist_th_m: f64, with_errors: bool) -> MetricData {
    let npos = cd.npos();
    if npos == 0 {
        return MetricData::no_predictions();
    }
    if cd.cand_start.len() != cd.num_pred() + 1 || dist_th_m > cd.cand_max_dist_m {
        let mut built = cd.clone();
        built.build_candidates(dist_th_m);
        return accumulate(&built, dist_th_m, with_errors);
    }
    let (is_tp, errs) = greedy_match(cd, dist_th_m, with_errors);
    if !is_tp.iter().any(|&t| t) {
        return MetricData::no_predictions();
    }
    let n = is_tp.len();
    let mut prec = Vec::with_capacity(n);
    let mut rec = Vec::with_capacity(n);
    let (mut tp, mut fp) = (0.0f64, 0.0f64);
    for &t in &is_tp {
        if t {
            tp += 1.0;
        } else {
            fp += 1.0;
        }
        prec.push(tp / (fp + tp));
        rec.push(tp / npos as f64);
    }
    let grid = recall_grid();
    let precision: Vec<f64> = grid.iter().map(|&r| np_interp(r, &rec, &prec, prec[0], 0.0)).collect();
    let confidence: Vec<f64> =
        grid.iter().map(|&r| np_interp(r, &rec, &cd.pred_score, cd.pred_score[0], 0.0)).collect();
    let mut md = MetricData {
        precision,
        confidence,
        trans_err: vec![1.0; NELEM],
        scale_err: vec![1.0; NELEM],
        orient_err: vec![1.0; NELEM],
    };
    if with_errors {
        let mut conf_asc = errs.score.clone();
        conf_asc.reverse();
        md.trans_err = resample_errors(&conf_asc, &errs.trans, &md.confidence);
        md.scale_err = resample_errors(&conf_asc, &errs.scale, &md.confidence);
        md.orient_err = resample_errors(&conf_asc, &errs.orient, &md.confidence);
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_difference_uses_a_floored_modulo() {
        // From yaw 3.0 to yaw -3.0 is 0.283 rad across ±π, not 6 rad.
        let d = angle_diff(-3.0, 3.0, 2.0 * PI);
        assert!((d - (2.0 * PI - 6.0)).abs() < 1e-12, "{d}");
        assert!((angle_diff(3.0, -3.0, 2.0 * PI) + (2.0 * PI - 6.0)).abs() < 1e-12);
        // A flip costs π.
        assert!((angle_diff(0.5, 0.5 + PI, 2.0 * PI).abs() - PI).abs() < 1e-12);
    }

    #[test]
    fn scale_error_compares_axes_elementwise() {
        // docs/nds.md#tp-errors: 2x4 against 4x2 footprints give IoU 1/3.
        let e = scale_err(&[2.0, 4.0, 1.0], &[4.0, 2.0, 1.0]);
        assert!((e - 2.0 / 3.0).abs() < 1e-15, "{e}");
        assert_eq!(scale_err(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]), 0.0);
    }

    #[test]
    fn pairwise_sum_matches_a_plain_sum_on_exact_values() {
        let v: Vec<f64> = (0..300).map(f64::from).collect();
        assert_eq!(pairwise_sum(&v), 44850.0);
        assert_eq!(np_mean(&[1.0, 2.0, 3.0]), 2.0);
        assert!(np_mean(&[]).is_nan());
    }
}
