//! # ringaug core
//!
//! The vocabulary under the stages: types every crate of the workspace speaks, with no stage's
//! logic: one camera's pixels ([`CameraRgbd`]) and a rig of N cameras ([`Rig`]), camera, LiDAR and class names ([`names`]), the encoders and the JPEG decoder of the
//! files ringaug writes and reads ([`encode`], [`jpeg`]), atomic files and locks ([`atomic`]), LiDAR points in the vehicle frame ([`points`]). Today the dense grid ([`grid::Grid`]) that depth maps, masks and id images are held
//! in, the square morphology the decomposition and the database reader share, and the `I/N`
//! shard of a job ([`Shard`]), and the layered TOML settings every entry point resolves
//! ([`settings`]).

pub mod atomic;
pub mod camera;
pub mod encode;
pub mod grid;
pub mod jpeg;
pub mod names;
pub mod points;
pub mod settings;
pub mod shard;

pub use atomic::{AtomicFile, host_name, lock_file, remove_stale_temporaries};
pub use camera::{CameraRgbd, RgbdView, Rig, RigError};
pub use grid::Grid;
pub use names::{CameraName, LaserName, ObjectClass};
pub use points::{CameraProjection, LidarPoint, PointColumns};
pub use shard::{Shard, ShardError};
