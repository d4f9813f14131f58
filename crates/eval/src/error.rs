//! Errors of loading and evaluation. Every error about a box names the file, the sample token and
//! the box's index in that sample's list (0-based, in file order).

use std::path::PathBuf;

/// What is wrong with one box.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoxProblem {
    /// The box is not a JSON object of the expected shape (missing field, wrong type, NaN literal,
    /// number out of range, ...). The text is serde_json's, with line and column.
    #[error("malformed box: {0}")]
    Malformed(String),
    /// `detection_name` is not one of `vehicle`, `pedestrian`, `cyclist`.
    #[error("unknown detection_name {0:?} (expected vehicle, pedestrian or cyclist)")]
    UnknownClass(String),
    /// A number is NaN or infinite.
    #[error("{field} is not finite ({value})")]
    NonFinite {
        /// Field name, e.g. `translation[1]`.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// The rotation quaternion's norm differs from 1 by more than [`crate::QUATERNION_NORM_TOLERANCE`].
    #[error("rotation quaternion is not a unit quaternion (norm {norm})")]
    NonUnitQuaternion {
        /// Euclidean norm of `[w, x, y, z]`.
        norm: f64,
    },
    /// A size component is zero or negative (the devkit's scale IoU asserts sizes > 0).
    #[error("size[{axis}] = {value} is not positive")]
    NonPositiveSize {
        /// 0 = width, 1 = length, 2 = height.
        axis: usize,
        /// The offending value.
        value: f64,
    },
    /// A prediction without `detection_score`.
    #[error("prediction has no detection_score")]
    MissingScore,
    /// A negative `detection_score` (the devkit's metric data assertion fails on them).
    #[error("detection_score {0} is negative")]
    NegativeScore(f64),
    /// The box's own `sample_token` field differs from the key it is listed under.
    #[error("box sample_token {0:?} differs from the sample it is listed under")]
    SampleTokenMismatch(String),
}

/// Every way loading or evaluation can fail.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}", file = .file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid JSON or not of the `{"meta": ..., "results": {...}}` shape, outside
    /// any box.
    #[error("{file}: malformed results file: {message}", file = .file.display())]
    Json {
        /// The file.
        file: PathBuf,
        /// serde_json's message with line and column.
        message: String,
    },
    /// One box is invalid.
    #[error("{file}: sample {sample:?}, box {index}: {problem}", file = .file.display())]
    BadBox {
        /// The file.
        file: PathBuf,
        /// The sample token the box is listed under.
        sample: String,
        /// The box's 0-based index in that sample's list.
        index: usize,
        /// What is wrong.
        problem: BoxProblem,
    },
    /// A sample token appears twice in `results`.
    #[error("{file}: sample {sample:?} appears more than once in results", file = .file.display())]
    DuplicateSample {
        /// The file.
        file: PathBuf,
        /// The repeated token.
        sample: String,
    },
    /// More predictions in one sample than the devkit allows (500).
    #[error(
        "{file}: sample {sample:?} has {count} predictions, more than the limit of {limit} (box {limit} is the first one over)",
        file = .file.display()
    )]
    TooManyBoxes {
        /// The file.
        file: PathBuf,
        /// The sample token.
        sample: String,
        /// Number of predictions in it.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// A prediction sample that the ground truth does not have.
    #[error(
        "{file}: sample {sample:?} (with {count} boxes, box 0 first) is not in the ground truth {gt_file}",
        file = .file.display(),
        gt_file = .gt_file.display()
    )]
    UnknownSample {
        /// The prediction file.
        file: PathBuf,
        /// The ground-truth file.
        gt_file: PathBuf,
        /// The sample token.
        sample: String,
        /// Number of predictions listed under it.
        count: usize,
    },
    /// A camera rig file is unreadable or invalid.
    #[error("{file}: invalid camera rig: {message}", file = .file.display())]
    Rig {
        /// The rig file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An invalid option value (range specification, band edges, ...).
    #[error("invalid configuration: {0}")]
    Config(String),
    /// Writing output (plots, JSON) failed.
    #[error("{file}: cannot write: {message}", file = .file.display())]
    Write {
        /// The file.
        file: PathBuf,
        /// What went wrong.
        message: String,
    },
}
