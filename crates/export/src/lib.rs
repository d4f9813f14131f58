//! # ringaug export
//!
//! Writers of what mmdet3d's PETR trains and is scored on (`docs/formats.md`):
//!
//! * [`epochs`]: E epochs of recomposed samples (objects inserted, rig perturbed) as five
//!   JPEGs of one fixed size per sample and mmdet3d 1.x info files, resumable and shardable;
//! * [`val`]: the un-augmented frames of a database, with their info file, the NDS* ground
//!   truth and the camera rig `ringaug eval` reads;
//! * [`nuscenes`]: the nuScenes detection results format, and mmdet3d prediction dumps → it;
//! * [`layout`]: one output size for all five views, intrinsics updated per camera;
//! * [`infos`]: the info-file schema (docs/mmdet3d.md#info-schema).
//!
//! Sampling stays in `ringaug-recompose`; this crate only lays out and writes.

pub mod epochs;
mod error;
pub mod infos;
pub mod layout;
pub mod nuscenes;
pub mod val;
pub mod views;

pub use epochs::{
    EpochsJob, EpochsManifest, EpochsReport, Progress, Quiet, Shard, Stage, merge, rows_read, run_epochs,
};
pub use error::ExportError;
pub use layout::{Size, ViewLayout};
pub use val::{ValReport, export_split};
pub use views::{Extras, ViewOptions};
