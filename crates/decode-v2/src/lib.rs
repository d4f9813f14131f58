//! # ringaug decode-v2
//!
//! Reads the Waymo Open Dataset's current perception release, v2: one Parquet file per
//! component and segment (`<root>/<component>/<segment>.parquet`), joined on their key columns
//! (segment, frame timestamp, camera or laser, object id) into the same [`RingFrame`]s the v1
//! TFRecord reader returns. No TensorFlow, no Python: the `parquet` and `arrow` crates, reading
//! only the columns a ring frame needs and streaming the large components batch by batch.
//!
//! It also writes v1 `Frame` messages as v2 components ([`SegmentWriter`]), following Waymo's
//! compat mapping, which `ringaug synth --format v2` uses.
//!
//! A separate crate from `ringaug-decode` because Parquet costs: the `parquet` crate with its
//! Arrow reader adds about four minutes to a clean release build on two cores; crates that
//! only need v1 (the Python bindings, the freespace and decomposition libraries) do not pay it.
//!
//! [`RingFrame`]: ringaug_decode::RingFrame

mod error;
mod read;
pub mod schema;
mod table;
pub mod value;
mod write;

pub use error::V2Error;
pub use read::{Dataset, FramePose, REQUIRED, SegmentFrames};
pub use schema::Component;
pub use write::{Converted, SegmentWriter, convert_tfrecord};
