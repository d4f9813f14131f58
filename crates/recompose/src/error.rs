//! Why a sample could not be made.

use std::path::PathBuf;

/// Why a database could not be opened or a sample could not be made. Every variant names the
/// file, segment, frame or key involved.
#[derive(Debug, thiserror::Error)]
pub enum RecomposeError {
    /// Reading the database failed (I/O, JSON, CRC, format version).
    #[error(transparent)]
    Db(#[from] ringaug_db::DbError),
    /// The folder is not a database.
    #[error("{path}: not a ringaug database (no db.json); build one with `ringaug build`", path = path.display())]
    NotADatabase {
        /// The folder.
        path: PathBuf,
    },
    /// A segment's file listed in the manifest is missing.
    #[error("{path}: missing (segment {segment} is listed in db.json)", path = path.display())]
    MissingFile {
        /// The file.
        path: PathBuf,
        /// Its segment.
        segment: String,
    },
    /// The database has no frames.
    #[error("{path}: the scene database holds no frames", path = path.display())]
    NoFrames {
        /// The database.
        path: PathBuf,
    },
    /// The object database is empty.
    #[error(
        "{path}: the object database is empty (no object of {segments} segment(s) passed the quality filters): nothing to insert",
        path = path.display()
    )]
    NoObjects {
        /// The database.
        path: PathBuf,
        /// Segments in it.
        segments: usize,
    },
    /// The sample index is beyond the scene database.
    #[error("sample index {index} is out of range: the scene database holds {frames} frames (0..{frames})")]
    IndexOutOfRange {
        /// Requested index.
        index: u64,
        /// Frames available.
        frames: usize,
    },
    /// The clip index is beyond the database's clips.
    #[error(
        "{path}: clip {clip} is out of range: the database holds {clips} clips of {len} frames {stride} apart (0..{clips}; recompose.clip.len, recompose.clip.stride)",
        path = path.display()
    )]
    ClipOutOfRange {
        /// The database.
        path: PathBuf,
        /// Requested clip.
        clip: u64,
        /// Clips available.
        clips: usize,
        /// Frames per clip.
        len: usize,
        /// Frames apart.
        stride: usize,
    },
    /// A stored item could not be decoded.
    #[error("{path}: segment {segment}, {item}: {message}", path = path.display())]
    Corrupt {
        /// The pack or index file.
        path: PathBuf,
        /// The segment.
        segment: String,
        /// What (frame and camera, or object).
        item: String,
        /// Why.
        message: String,
    },
    /// The settings ask for a camera a frame of the database does not have.
    #[error("{path}: segment {segment}, frame {frame} has no camera {camera} (recompose.cameras)", path = path.display())]
    MissingCamera {
        /// The scene index.
        path: PathBuf,
        /// The segment.
        segment: String,
        /// The frame.
        frame: usize,
        /// The camera asked for.
        camera: ringaug_core::CameraName,
    },
    /// A frame's cameras make no rig: none at all, or one of them twice.
    #[error("{path}: segment {segment}, frame {frame}: {source}", path = path.display())]
    Rig {
        /// The scene index.
        path: PathBuf,
        /// The segment.
        segment: String,
        /// The frame.
        frame: usize,
        /// What is wrong.
        source: ringaug_core::RigError,
    },
    /// The settings are unusable.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The re-render of a perturbed rig refused its inputs.
    #[error(transparent)]
    Rewarp(#[from] crate::rewarp::RewarpError),
    /// The GPU re-render failed.
    #[cfg(feature = "gpu")]
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
}
