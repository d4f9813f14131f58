//! Typed errors of the writers; each names the file, the sample or the setting.

use std::path::PathBuf;

/// What went wrong while exporting.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// An output size that PETR cannot take.
    #[error("size {size}: {why}")]
    Size {
        /// As given.
        size: String,
        /// What is wrong.
        why: String,
    },
    /// Reading or writing a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A JSON file that does not parse or holds the wrong fields.
    #[error("{}: {message}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Encoding an image.
    #[error("{}: {source}", path.display())]
    Encode {
        /// The file it was for.
        path: PathBuf,
        /// The cause.
        source: ringaug_core::encode::EncodeError,
    },
    /// Recomposing a sample.
    #[error("epoch {epoch} index {index}: {source}")]
    Sample {
        /// Epoch.
        epoch: u64,
        /// Index.
        index: u64,
        /// The cause.
        source: ringaug_recompose::RecomposeError,
    },
    /// Recomposing a clip.
    #[error("epoch {epoch} clip {clip}: {source}")]
    Clip {
        /// Epoch.
        epoch: u64,
        /// Clip.
        clip: u64,
        /// The cause.
        source: ringaug_recompose::RecomposeError,
    },
    /// Loading a database frame.
    #[error("database frame {index}: {source}")]
    Frame {
        /// Frame index.
        index: usize,
        /// The cause.
        source: ringaug_recompose::RecomposeError,
    },
    /// An output folder written by another run (other database, settings or seed).
    #[error("{}: {what} differs from this run's ({found} there, {expected} now); use another --out or the same settings", path.display())]
    Mismatch {
        /// The manifest.
        path: PathBuf,
        /// Which field.
        what: String,
        /// In the manifest.
        found: String,
        /// Requested now.
        expected: String,
    },
    /// A prediction that cannot be converted.
    #[error("{}: {message}", path.display())]
    Prediction {
        /// The prediction file.
        path: PathBuf,
        /// What is wrong (names the sample and the field).
        message: String,
    },
    /// Shards not finished yet (`--merge` before every shard is done).
    #[error(
        "{missing} of {total} samples are not written yet (first: epoch {first_epoch} index {first_index}); finish every shard before --merge"
    )]
    Incomplete {
        /// Samples missing.
        missing: usize,
        /// Samples in all.
        total: usize,
        /// The first missing sample's epoch ...
        first_epoch: u64,
        /// ... and index.
        first_index: u64,
    },
    /// A bad request (options that do not fit the database).
    #[error("{0}")]
    Invalid(String),
}

/// `Io` for `path`.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io { path: path.to_path_buf(), source }
}
