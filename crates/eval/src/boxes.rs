//! Boxes, samples and the nuScenes detection results format, parsed in file order.

use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::HashSet;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::{self, DeserializeSeed, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};

use crate::error::{BoxProblem, EvalError};

/// Largest allowed deviation of a rotation quaternion's norm from 1.
///
/// Quaternions written from `float32` are off by ~1e-7; anything beyond 1e-4 is taken as a bug
/// in the exporter (a yaw packed as `[0, 0, 0, yaw]`, a missing normalisation, ...).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-4;

/// Most predictions the devkit accepts in one sample.
pub const MAX_BOXES_PER_SAMPLE: usize = 500;

/// The three scored classes. Devkit names: `car`, `pedestrian`, `bicycle`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DetectionClass {
    /// Waymo `TYPE_VEHICLE`.
    Vehicle,
    /// Waymo `TYPE_PEDESTRIAN`.
    Pedestrian,
    /// Waymo `TYPE_CYCLIST` (bike and rider in one box).
    Cyclist,
}

impl DetectionClass {
    /// All classes in report order.
    pub const ALL: [DetectionClass; 3] = [Self::Vehicle, Self::Pedestrian, Self::Cyclist];

    /// The `detection_name` spelling.
    pub fn name(self) -> &'static str {
        match self {
            Self::Vehicle => "vehicle",
            Self::Pedestrian => "pedestrian",
            Self::Cyclist => "cyclist",
        }
    }

    /// Parses a `detection_name`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "vehicle" => Some(Self::Vehicle),
            "pedestrian" => Some(Self::Pedestrian),
            "cyclist" => Some(Self::Cyclist),
            _ => None,
        }
    }

    /// Index into [`DetectionClass::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for DetectionClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One validated box, in the vehicle frame of its sample.
#[derive(Debug, Clone, PartialEq)]
pub struct DetBox {
    /// Centre `[x, y, z]` in metres, vehicle frame (+x forward, +y left, +z up).
    pub translation: [f64; 3],
    /// `[width, length, height]` in metres (nuScenes order; Waymo's is length, width, height).
    pub size: [f64; 3],
    /// Unit quaternion `[w, x, y, z]`, vehicle frame.
    pub rotation: [f64; 4],
    /// Class.
    pub class: DetectionClass,
    /// Confidence; `None` for ground truth.
    pub score: Option<f64>,
    /// Lidar points inside the box, when known (ground truth).
    pub num_pts: Option<i64>,
}

impl DetBox {
    /// Ego distance in metres: the norm of the centre's `(x, y)`, computed as the devkit does.
    pub fn ego_dist_m(&self) -> f64 {
        let [x, y, _] = self.translation;
        (x * x + y * y).sqrt()
    }

    /// Yaw in radians: the heading of the box's +x axis rotated by the (normalised) quaternion.
    pub fn yaw_rad(&self) -> f64 {
        let [w, x, y, z] = self.rotation;
        let n2 = w * w + x * x + y * y + z * z;
        let r00 = 1.0 - 2.0 * (y * y + z * z) / n2;
        let r10 = 2.0 * (x * y + w * z) / n2;
        r10.atan2(r00)
    }
}

/// All boxes of one sample (one frame), in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The sample token (the key in `results`).
    pub token: String,
    /// Its boxes, in file order.
    pub boxes: Vec<DetBox>,
}

/// Whether a file holds ground truth or predictions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxKind {
    /// Ground truth: `detection_score` is ignored, `num_pts` is read.
    GroundTruth,
    /// Predictions: `detection_score` is required and non-negative; at most 500 per sample.
    Prediction,
}

/// A parsed results file: samples in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSet {
    /// Where it came from (for error messages).
    pub file: PathBuf,
    /// Ground truth or predictions.
    pub kind: BoxKind,
    /// The `meta` object, if any, untouched.
    pub meta: Option<serde_json::Value>,
    /// Samples in file order.
    pub samples: Vec<Sample>,
}

impl BoxSet {
    /// Total number of boxes.
    pub fn num_boxes(&self) -> usize {
        self.samples.iter().map(|s| s.boxes.len()).sum()
    }
}

/// Reads and validates a ground-truth file.
pub fn load_gt(path: impl AsRef<Path>) -> Result<BoxSet, EvalError> {
    load(path.as_ref(), BoxKind::GroundTruth)
}

/// Reads and validates a prediction file.
pub fn load_pred(path: impl AsRef<Path>) -> Result<BoxSet, EvalError> {
    load(path.as_ref(), BoxKind::Prediction)
}

/// Reads the ground truth and the predictions at once, on two threads (parsing dominates the
/// run time of an evaluation).
pub fn load_gt_pred(
    gt_path: impl AsRef<Path>,
    pred_path: impl AsRef<Path>,
) -> Result<(BoxSet, BoxSet), EvalError> {
    let (gt_path, pred_path) = (gt_path.as_ref(), pred_path.as_ref());
    std::thread::scope(|scope| {
        let pred = scope.spawn(|| load(pred_path, BoxKind::Prediction));
        let gt = load(gt_path, BoxKind::GroundTruth)?;
        let pred = pred.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))?;
        Ok((gt, pred))
    })
}

fn load(path: &Path, kind: BoxKind) -> Result<BoxSet, EvalError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| EvalError::Io { file: path.to_path_buf(), source })?;
    parse_str(&text, path, kind)
}

/// Parses results-format JSON text; `file` only names it in errors.
pub fn parse_str(text: &str, file: impl AsRef<Path>, kind: BoxKind) -> Result<BoxSet, EvalError> {
    let file = file.as_ref().to_path_buf();
    let location: RefCell<Option<(String, usize)>> = RefCell::new(None);
    let mut de = serde_json::Deserializer::from_str(text);
    let parsed = FileSeed { location: &location }.deserialize(&mut de).and_then(|v| de.end().map(|()| v));
    let (meta, raw) = match parsed {
        Ok(v) => v,
        Err(e) => {
            return Err(match location.into_inner() {
                Some((sample, index)) => {
                    EvalError::BadBox { file, sample, index, problem: BoxProblem::Malformed(e.to_string()) }
                }
                None => EvalError::Json { file, message: e.to_string() },
            });
        }
    };
    let mut seen = HashSet::with_capacity(raw.len());
    let mut samples = Vec::with_capacity(raw.len());
    for (token, boxes) in raw {
        if !seen.insert(token.clone()) {
            return Err(EvalError::DuplicateSample { file, sample: token });
        }
        if kind == BoxKind::Prediction && boxes.len() > MAX_BOXES_PER_SAMPLE {
            return Err(EvalError::TooManyBoxes {
                file,
                sample: token,
                count: boxes.len(),
                limit: MAX_BOXES_PER_SAMPLE,
            });
        }
        let mut out = Vec::with_capacity(boxes.len());
        for (index, b) in boxes.into_iter().enumerate() {
            match validate(b, &token, kind) {
                Ok(b) => out.push(b),
                Err(problem) => {
                    return Err(EvalError::BadBox { file, sample: token, index, problem });
                }
            }
        }
        samples.push(Sample { token, boxes: out });
    }
    Ok(BoxSet { file, kind, meta, samples })
}

fn check_finite(values: &[f64], name: &str) -> Result<(), BoxProblem> {
    for (i, &v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(BoxProblem::NonFinite { field: format!("{name}[{i}]"), value: v });
        }
    }
    Ok(())
}

fn validate(b: RawBox<'_>, token: &str, kind: BoxKind) -> Result<DetBox, BoxProblem> {
    if let Some(t) = &b.sample_token
        && t.as_ref() != token
    {
        return Err(BoxProblem::SampleTokenMismatch(t.to_string()));
    }
    let class = DetectionClass::from_name(&b.detection_name)
        .ok_or_else(|| BoxProblem::UnknownClass(b.detection_name.to_string()))?;
    check_finite(&b.translation, "translation")?;
    check_finite(&b.size, "size")?;
    check_finite(&b.rotation, "rotation")?;
    for (axis, &value) in b.size.iter().enumerate() {
        if value <= 0.0 {
            return Err(BoxProblem::NonPositiveSize { axis, value });
        }
    }
    let norm = b.rotation.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(BoxProblem::NonUnitQuaternion { norm });
    }
    let score = match kind {
        BoxKind::GroundTruth => None,
        BoxKind::Prediction => {
            let s = b.detection_score.ok_or(BoxProblem::MissingScore)?;
            if !s.is_finite() {
                return Err(BoxProblem::NonFinite { field: "detection_score".into(), value: s });
            }
            if s < 0.0 {
                return Err(BoxProblem::NegativeScore(s));
            }
            Some(s)
        }
    };
    Ok(DetBox {
        translation: b.translation,
        size: b.size,
        rotation: b.rotation,
        class,
        score,
        num_pts: match kind {
            BoxKind::GroundTruth => b.num_pts,
            BoxKind::Prediction => None,
        },
    })
}

/// A box as written; unknown fields (velocity, attribute_name, ego_translation) are ignored.
/// Strings borrow from the text unless they contain escapes.
#[derive(Deserialize)]
struct RawBox<'a> {
    #[serde(default, borrow)]
    sample_token: Option<Cow<'a, str>>,
    translation: [f64; 3],
    size: [f64; 3],
    rotation: [f64; 4],
    #[serde(borrow)]
    detection_name: Cow<'a, str>,
    #[serde(default)]
    detection_score: Option<f64>,
    #[serde(default)]
    num_pts: Option<i64>,
}

type RawSamples<'a> = Vec<(String, Vec<RawBox<'a>>)>;

/// Top-level object: `meta` kept, `results` parsed in order, anything else skipped.
struct FileSeed<'a> {
    location: &'a RefCell<Option<(String, usize)>>,
}

impl<'de> DeserializeSeed<'de> for FileSeed<'_> {
    type Value = (Option<serde_json::Value>, RawSamples<'de>);
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for FileSeed<'_> {
    type Value = (Option<serde_json::Value>, RawSamples<'de>);
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(r#"an object {"meta": {...}, "results": {sample_token: [box, ...]}}"#)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut meta = None;
        let mut results = None;
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "meta" => meta = Some(map.next_value::<serde_json::Value>()?),
                "results" => {
                    if results.is_some() {
                        return Err(de::Error::duplicate_field("results"));
                    }
                    results = Some(map.next_value_seed(ResultsSeed { location: self.location })?);
                }
                _ => {
                    map.next_value::<IgnoredAny>()?;
                }
            }
        }
        let results = results.ok_or_else(|| de::Error::missing_field("results"))?;
        Ok((meta, results))
    }
}

struct ResultsSeed<'a> {
    location: &'a RefCell<Option<(String, usize)>>,
}

impl<'de> DeserializeSeed<'de> for ResultsSeed<'_> {
    type Value = RawSamples<'de>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for ResultsSeed<'_> {
    type Value = RawSamples<'de>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an object mapping sample tokens to lists of boxes")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::with_capacity(map.size_hint().unwrap_or(0));
        while let Some(token) = map.next_key::<String>()? {
            let boxes = map.next_value_seed(BoxListSeed { token: &token, location: self.location })?;
            out.push((token, boxes));
        }
        Ok(out)
    }
}

struct BoxListSeed<'a> {
    token: &'a str,
    location: &'a RefCell<Option<(String, usize)>>,
}

impl<'de> DeserializeSeed<'de> for BoxListSeed<'_> {
    type Value = Vec<RawBox<'de>>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for BoxListSeed<'_> {
    type Value = Vec<RawBox<'de>>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a list of boxes for sample {:?}", self.token)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0));
        loop {
            match seq.next_element::<RawBox<'de>>() {
                Ok(Some(b)) => out.push(b),
                Ok(None) => return Ok(out),
                Err(e) => {
                    *self.location.borrow_mut() = Some((self.token.to_owned(), out.len()));
                    return Err(e);
                }
            }
        }
    }
}
