//! # ringaug core
//!
//! The vocabulary under the stages: types every crate of the workspace speaks, with no stage's
//! logic. Today the dense grid ([`grid::Grid`]) that depth maps, masks and id images are held
//! in, the square morphology the decomposition and the database reader share, and the `I/N`
//! shard of a job ([`Shard`]), and the layered TOML settings every entry point resolves
//! ([`settings`]).

pub mod grid;
pub mod settings;
pub mod shard;

pub use grid::Grid;
pub use shard::{Shard, ShardError};
