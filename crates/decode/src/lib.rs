//! # ringaug decode
//!
//! Reads Waymo Open Dataset v1 perception segments natively: TFRecord framing, the `Frame`
//! protobuf, and the typed ring frame that every later stage consumes.
//!
//! ## Concepts
//!
//! * **Records** ([`tfrecord`]): a segment file is a stream of CRC-checked records, one
//!   serialized `Frame` each. The reader streams (a 1 GB segment is never in memory), checks both
//!   masked CRC32Cs, caps lengths before allocating, and can skip corrupt records.
//! * **Messages** ([`proto`]): our own prost definitions of the Waymo v1 subset we use, with
//!   Waymo's field numbers and scalar types. No `protoc`, no build script.
//! * **Ring frames** ([`RingFrame`]): calibrations and images keyed by camera *name* (Waymo's
//!   lists are not in name order), 3D labels in the vehicle frame, LiDAR range images kept
//!   compressed until asked for ([`point_cloud`]), JPEGs decoded on demand ([`jpeg`]).
//! * **Errors** name the file, the record index and the byte offset ([`FrameReader`]).

pub mod frame;
mod frame_error;
pub mod lidar;
pub mod proto;
mod reader;
mod summary;
pub mod tfrecord;

pub use frame::{CameraView, FrameError, Label2d, Label3d, RingFrame, movable_boxes};
pub use lidar::{
    LidarCalibration, LidarError, LidarPoint, PointColumns, point_cloud, point_cloud_without_projections,
    point_positions,
};
// The vocabulary lives in ringaug-core; re-exported so that `ringaug_decode::CameraName` and
// friends keep working for the decoder's users.
pub use reader::{DecodeError, FrameReader};
pub use ringaug_core::atomic::{AtomicFile, host_name, lock_file, remove_stale_temporaries};
pub use ringaug_core::names::{CameraName, LaserName, ObjectClass};
pub use ringaug_core::{encode, jpeg, names};
pub use summary::{CameraSummary, FrameSummary};
pub use tfrecord::{ReaderOptions, RecordError, RecordReader, RecordWriter};
