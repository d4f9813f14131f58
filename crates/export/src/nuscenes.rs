//! NDS* inputs in the nuScenes detection results format, in each sample's vehicle frame (what
//! `ringaug eval` reads): the ground truth of a validation export, its camera rig, and PETR's
//! predictions converted from mmdet3d's dumps (docs/mmdet3d.md#predictions).
//!
//! Per box: `translation` = the box centre (mmdet3d's bottom z + h/2), `size` = [w, l, h],
//! `rotation` = [cos(yaw/2), 0, 0, sin(yaw/2)], `velocity` = [0, 0], `attribute_name` = "".
//! The sample token is `{context_name}_{timestamp}`.

use crate::error::ExportError;
use crate::infos::{InfoFile, class_of_name};
use ringaug_core::{ObjectClass, Rig};
use ringaug_geometry::{Box3, MmdetBox, NuScenesBox};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::Path;

/// The devkit's limit of boxes per sample.
pub const MAX_BOXES_PER_SAMPLE: usize = 500;

/// The sample token of a frame.
pub fn token(context_name: &str, timestamp: i64) -> String {
    format!("{context_name}_{timestamp}")
}

/// One box of a results file.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ResultBox {
    /// Its sample.
    pub sample_token: String,
    /// Centre (m).
    pub translation: [f64; 3],
    /// [w, l, h] (m).
    pub size: [f64; 3],
    /// [w, x, y, z].
    pub rotation: [f64; 4],
    /// Always [0, 0] (Waymo infos carry no velocity).
    pub velocity: [f64; 2],
    /// `vehicle`, `pedestrian`, `cyclist`.
    pub detection_name: &'static str,
    /// Score (predictions; −1 for ground truth, as the devkit writes it).
    pub detection_score: f64,
    /// Always "".
    pub attribute_name: &'static str,
    /// LiDAR points in the box (ground truth, when known).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub num_pts: Option<i64>,
}

impl ResultBox {
    /// The box of `b` (vehicle frame, Waymo centre box).
    pub fn new(sample_token: &str, class: ObjectClass, b: &Box3, score: f64, num_pts: Option<i64>) -> Self {
        let n = NuScenesBox::from(b);
        Self {
            sample_token: sample_token.to_string(),
            translation: n.translation,
            size: n.size,
            rotation: n.rotation,
            velocity: [0.0, 0.0],
            detection_name: class.as_str(),
            detection_score: score,
            attribute_name: "",
            num_pts,
        }
    }
}

/// A results document `{meta, results}`; samples keep the given order.
pub fn results_json(samples: &[(String, Vec<ResultBox>)]) -> Value {
    let results: serde_json::Map<String, Value> =
        samples.iter().map(|(t, b)| (t.clone(), json!(b))).collect();
    json!({
        "meta": {
            "use_camera": true, "use_lidar": false, "use_radar": false,
            "use_map": false, "use_external": false,
        },
        "results": results,
    })
}

/// The `ringaug eval --rig` file of a set of cameras: per camera its yaw (the azimuth in the
/// middle of its horizontal field of view) and that field of view, both from the written view's
/// intrinsics.
pub fn rig_json(cameras: &Rig) -> Value {
    let cams: Vec<Value> = rig_fov(cameras)
        .into_iter()
        .map(|(name, yaw_deg, hfov_deg)| json!({"name": name, "yaw_deg": yaw_deg, "hfov_deg": hfov_deg}))
        .collect();
    json!({ "cameras": cams })
}

/// The same rig as `ringaug eval --rig` applies it.
pub fn rig_visibility(cameras: &Rig) -> Result<ringaug_eval::AzimuthFov, ExportError> {
    ringaug_eval::AzimuthFov::from_degrees(rig_fov(cameras).iter().map(|(n, y, h)| (n.as_str(), *y, *h)))
        .map_err(ExportError::Invalid)
}

/// (name, yaw_deg, hfov_deg) per camera.
fn rig_fov(cameras: &Rig) -> Vec<(String, f64, f64)> {
    cameras
        .iter()
        .map(|(name, c)| {
            let i = &c.intrinsics;
            // Horizontal angles of the left and right image borders about the optical axis.
            let left = (i.c_x_px / i.f_x_px).atan();
            let right = ((f64::from(c.width_px) - i.c_x_px) / i.f_x_px).atan();
            let r = c.vehicle_from_camera.rotation();
            // OpenCV camera: z forward, x right. Azimuth of the axis, counter-clockwise from +x.
            let axis = r.col(2);
            let yaw = axis.y.atan2(axis.x) + (left - right) / 2.0;
            (name.as_str().to_string(), yaw.to_degrees(), (left + right).to_degrees())
        })
        .collect()
}

/// One sample of a prediction dump: the mmdet3d `pred_instances_3d` of one frame.
#[derive(Clone, Debug, Default, Deserialize)]
struct DumpSample {
    #[serde(default)]
    sample_idx: Option<u64>,
    #[serde(default)]
    context_name: Option<String>,
    #[serde(default)]
    timestamp: Option<i64>,
    #[serde(default)]
    pred_instances_3d: Option<DumpInstances>,
    #[serde(flatten)]
    flat: Option<DumpInstances>,
}

#[derive(Clone, Debug, Default, Deserialize)]
struct DumpInstances {
    bboxes_3d: Vec<Vec<f64>>,
    scores_3d: Vec<f64>,
    labels_3d: Vec<i64>,
}

/// Convert a prediction dump (JSON: a list of mmdet3d results, each `{sample_idx?,
/// context_name?, timestamp?, pred_instances_3d: {bboxes_3d, scores_3d, labels_3d}}` or the
/// same fields flat) into a results document over every sample of `infos`. A result finds its
/// frame by (`context_name`, `timestamp`) when it has them, else by `sample_idx` = the position
/// in `infos`. `classes` is the model's class order (the config's `metainfo.classes`).
pub fn convert_predictions(
    infos: &InfoFile,
    dump: &str,
    pred_path: &Path,
    classes: &[String],
) -> Result<(Value, PredictionStats), ExportError> {
    let bad = |message: String| ExportError::Prediction { path: pred_path.to_path_buf(), message };
    let classes: Vec<ObjectClass> = classes
        .iter()
        .map(|c| {
            class_of_name(c).ok_or_else(|| bad(format!("class {c:?} is not one of Car, Pedestrian, Cyclist")))
        })
        .collect::<Result<_, _>>()?;
    let dump: Vec<DumpSample> =
        serde_json::from_str(dump).map_err(|e| bad(format!("not a prediction dump: {e}")))?;
    let tokens: Vec<String> = infos.data_list.iter().map(|s| token(&s.context_name, s.timestamp)).collect();
    let by_token: BTreeMap<&str, usize> = tokens.iter().enumerate().map(|(i, t)| (t.as_str(), i)).collect();
    let mut boxes: Vec<Option<Vec<ResultBox>>> = vec![None; tokens.len()];
    let mut stats = PredictionStats::default();
    for (k, d) in dump.into_iter().enumerate() {
        let at = |what: &str| format!("result {k}: {what}");
        let slot = match (&d.context_name, d.timestamp, d.sample_idx) {
            (Some(c), Some(t), _) => *by_token
                .get(token(c, t).as_str())
                .ok_or_else(|| bad(at(&format!("frame {c} {t} is not in the info file"))))?,
            (_, _, Some(i)) if (i as usize) < tokens.len() => i as usize,
            (_, _, Some(i)) => {
                return Err(bad(at(&format!("sample_idx {i} beyond the {} frames", tokens.len()))));
            }
            _ => return Err(bad(at("neither context_name + timestamp nor sample_idx"))),
        };
        if boxes[slot].is_some() {
            return Err(bad(at(&format!("a second result for frame {}", tokens[slot]))));
        }
        let inst = d.pred_instances_3d.or(d.flat).ok_or_else(|| bad(at("no pred_instances_3d")))?;
        let n = inst.bboxes_3d.len();
        if inst.scores_3d.len() != n || inst.labels_3d.len() != n {
            return Err(bad(at(&format!(
                "{n} boxes, {} scores, {} labels",
                inst.scores_3d.len(),
                inst.labels_3d.len()
            ))));
        }
        let mut out = Vec::with_capacity(n);
        for (j, ((b, s), l)) in inst.bboxes_3d.iter().zip(&inst.scores_3d).zip(&inst.labels_3d).enumerate() {
            let at = |what: String| bad(format!("result {k} box {j}: {what}"));
            let class = usize::try_from(*l)
                .ok()
                .and_then(|l| classes.get(l))
                .ok_or_else(|| at(format!("label {l} is not a class index (0..{})", classes.len())))?;
            let [x, y, z_bottom, l, w, h, yaw] = match b.get(..7) {
                Some(&[a, b, c, d, e, f, g]) => [a, b, c, d, e, f, g],
                _ => return Err(at(format!("{} numbers, expected 7 (or 9 with velocity)", b.len()))),
            };
            if ![x, y, z_bottom, l, w, h, yaw, *s].iter().all(|v| v.is_finite())
                || l <= 0.0
                || w <= 0.0
                || h <= 0.0
                || *s < 0.0
            {
                return Err(at(format!("not a box: {b:?} score {s}")));
            }
            let box3 = Box3::from(&MmdetBox { x, y, z_bottom, l, w, h, yaw });
            out.push(ResultBox::new(&tokens[slot], *class, &box3, *s, None));
        }
        // The devkit keeps at most 500 per sample: the best-scored, ties in dump order.
        if out.len() > MAX_BOXES_PER_SAMPLE {
            stats.truncated += out.len() - MAX_BOXES_PER_SAMPLE;
            out.sort_by(|a, b| b.detection_score.total_cmp(&a.detection_score));
            out.truncate(MAX_BOXES_PER_SAMPLE);
        }
        stats.boxes += out.len();
        stats.results += 1;
        boxes[slot] = Some(out);
    }
    stats.frames = tokens.len();
    stats.frames_without_result = boxes.iter().filter(|b| b.is_none()).count();
    let samples: Vec<(String, Vec<ResultBox>)> =
        tokens.into_iter().zip(boxes).map(|(t, b)| (t, b.unwrap_or_default())).collect();
    Ok((results_json(&samples), stats))
}

/// What a conversion did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct PredictionStats {
    /// Frames of the info file (every one is in the output).
    pub frames: usize,
    /// Results read.
    pub results: usize,
    /// Frames no result named (written with no boxes).
    pub frames_without_result: usize,
    /// Boxes written.
    pub boxes: usize,
    /// Boxes beyond 500 per sample dropped (the lowest-scored).
    pub truncated: usize,
}

/// Reads mmengine's `DumpResults` pickle and prints the JSON form [`convert_predictions`]
/// reads; run with the training environment's Python (torch and mmdet3d importable, since the
/// pickle holds their objects).
pub const PICKLE_READER_PY: &str = r#"
import json, pickle, sys

def plain(v):
    if hasattr(v, "tensor"):
        v = v.tensor
    if hasattr(v, "detach"):
        v = v.detach().cpu()
    if hasattr(v, "tolist"):
        return v.tolist()
    return v

with open(sys.argv[1], "rb") as f:
    results = pickle.load(f)
if not isinstance(results, list):
    sys.exit("not a DumpResults pickle: a %s, not a list" % type(results).__name__)
out = []
for k, r in enumerate(results):
    if not isinstance(r, dict):
        sys.exit("result %d: a %s, not a dict" % (k, type(r).__name__))
    p = r.get("pred_instances_3d")
    if p is None:
        sys.exit("result %d: no pred_instances_3d" % k)
    if hasattr(p, "to_dict"):
        p = p.to_dict()
    item = {"pred_instances_3d": {key: plain(p[key]) for key in ("bboxes_3d", "scores_3d", "labels_3d")}}
    for key in ("sample_idx", "context_name", "timestamp"):
        if key in r:
            item[key] = plain(r[key])
    out.append(item)
json.dump(out, sys.stdout)
"#;
