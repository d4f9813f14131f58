//! # ringaug recompose
//!
//! Recombines the decomposed scenes and objects of `ringaug build` into new five-camera
//! training samples (paper "Object-Scene Recomposition"), geometrically exact in every camera.
//!
//! ## Concepts
//!
//! * **Key** ([`SampleKey`]): a sample is a pure function of (databases, configuration, seed,
//!   epoch, index). Each decision draws from its own PCG-64 stream seeded by a hash of the key
//!   and the decision ([`Stream`]), so no output depends on threads, machines or other draws.
//! * **Scene**: index i is frame i of the scene database (segments in sorted order); raw or
//!   empty by `r_empty`, exact within every block of `mix_block` consecutive indices.
//! * **Placement** ([`place`]): positions uniform over the frame's valid, camera-visible
//!   freespace cells, jittered within the cell; a database object chosen by the view rule
//!   (rotate about the vehicle z axis from its source bearing to the target bearing and add the
//!   same angle to its yaw) and the distance rule `r_target > r_source · (1 − d_r)`; the box
//!   bottom on the frame's ground plane; its footprint on valid cells; no BEV overlap with the
//!   scene's labels or other placed boxes.
//! * **Rendering** ([`raster`]): one z-buffered rasterizer per camera from the same 3D model
//!   (its source-pixel mesh, then per-point footprints into what the mesh left empty), so views
//!   agree at seams; scene pixels nearer than the object keep the scene.
//! * **Rig perturbation** ([`rig`], [`rewarp`]): the whole rig moves as one body (pitch, roll,
//!   forward shift by default); every camera is re-rendered from the RGB-D of all five, with an
//!   `observed` mask, and the labels move into the moved rig's frame. With the cargo feature
//!   `gpu`, [`gpu::GpuRewarp`] draws the re-render's mesh and point passes through wgpu's Vulkan
//!   backend; the CPU path stays the reference.
//! * **Occlusion** (τ_o drawn per sample): measured over the object's pixels in all cameras
//!   together; a newcomer hidden beyond τ_o, or that would hide more than τ_o of an object
//!   already present, is rejected. Objects are inserted near → far.
//!
//! ## Use
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use ringaug_recompose::{Database, RecomposeConfig, Recomposer, SampleKey};
//! let db = Database::open("out/demo/db".as_ref())?;
//! let recomposer = Recomposer::new(db, RecomposeConfig::default())?;
//! let sample = recomposer.sample(SampleKey::new(0, 0, 0))?;
//! println!("{}", serde_json::to_string(&sample.to_json())?);
//! # Ok(()) }
//! ```

pub mod clip;
pub mod config;
mod error;
#[cfg(feature = "gpu")]
pub mod gpu;
mod key;
mod models;
pub mod place;
pub mod raster;
pub mod rewarp;
pub mod rig;
pub mod sample;
mod scratch;
pub mod store;

pub use clip::{Clip, ClipFrame, ClipTrack};
pub use config::{ClassBalance, ClipConfig, FootprintCheck, RawScenes, RecomposeConfig, ViewRule};
pub use error::RecomposeError;
pub use key::{ClipKey, SampleKey, Stream};
pub use rewarp::{
    Neighbours, RewarpParams, RewarpStats, Rewarped, RgbdView, rewarp_ring, rewarp_ring_rows,
    rewarp_ring_with, rewarp_ring_within,
};
pub use rig::{RigConfig, RigMotion};
pub use ringaug_core::CameraRgbd;
pub use sample::{CameraView, Recomposer, RowsOf, Sample, SampleObject, Source, Stats};
pub use store::{Database, DbObject, Scene};
