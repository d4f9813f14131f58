//! Errors: each names the file, the component, and where it can the row group and the row.

use crate::schema::Component;
use std::path::PathBuf;

/// What went wrong reading or writing a v2 dataset.
#[derive(Debug, thiserror::Error)]
pub enum V2Error {
    /// The path is not a v2 dataset root.
    #[error(
        "{}: not a Waymo v2 dataset root (expected component folders such as camera_image/ and vehicle_pose/ holding <segment>.parquet files)",
        path.display()
    )]
    NotARoot {
        /// The path given.
        path: PathBuf,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A component a ring frame needs is absent for this segment.
    #[error("segment {segment}: component {component} is missing (no {})", path.display())]
    MissingComponent {
        /// The segment.
        segment: String,
        /// The component.
        component: Component,
        /// The file that was looked for.
        path: PathBuf,
    },
    /// The file is not Parquet, or its footer, metadata or pages are damaged.
    #[error("{} ({component}): {message}", path.display())]
    Parquet {
        /// The file.
        path: PathBuf,
        /// Its component.
        component: Component,
        /// What the Parquet reader said.
        message: String,
    },
    /// A column the component must have is absent.
    #[error("{} ({component}): no column `{column}`", path.display())]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// Its component.
        component: Component,
        /// The column.
        column: String,
    },
    /// A value is missing, of the wrong type, or inconsistent.
    #[error("{} ({component}), row group {row_group}, row {row}: {message}", path.display())]
    Row {
        /// The file.
        path: PathBuf,
        /// Its component.
        component: Component,
        /// The row group.
        row_group: usize,
        /// The row within the row group.
        row: usize,
        /// What is wrong.
        message: String,
    },
    /// The assembled frame is not a valid ring frame.
    #[error("segment {segment}, frame {timestamp_micros}: {source}")]
    Frame {
        /// The segment.
        segment: String,
        /// The frame's timestamp (µs).
        timestamp_micros: i64,
        /// What is wrong.
        source: ringaug_decode::FrameError,
    },
    /// The components of a segment do not agree (a frame without rows where every frame has
    /// some, a timestamp that is no frame).
    #[error("segment {segment}, frame {timestamp_micros}: {message}")]
    Mismatch {
        /// The segment.
        segment: String,
        /// The frame's timestamp (µs).
        timestamp_micros: i64,
        /// What is wrong.
        message: String,
    },
    /// A v1 input being converted could not be read.
    #[error("{}: {message}", path.display())]
    V1 {
        /// The TFRecord.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Writing a component failed.
    #[error("{} ({component}): cannot write: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Its component.
        component: Component,
        /// What is wrong.
        message: String,
    },
}
