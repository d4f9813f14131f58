//! # ringaug synth
//!
//! Waymo-format segments from a procedural 3D street whose every property is known: the
//! project's test bed and demo data. No real Waymo frame with LiDAR can be had here, and real
//! frames never come with the truth needed to measure insertion and perturbation.
//!
//! ## Concepts
//!
//! * **World** ([`World`]): a street in its own *world frame* (ground z = 0, road along +x):
//!   lanes with markings, bike lanes, sidewalks, building fronts, poles, trees and bushes, and
//!   movable vehicles, pedestrians and cyclists, textured, on lanes that keep them apart. The ego
//!   drives along the road at 10 Hz; objects keep stable ids.
//! * **Renderer** ([`render`]): one ray per pixel through any [`Lens`] — Waymo's distorted camera
//!   or an ideal pinhole — returning colour, optical-axis depth and instance ids. The scene is any
//!   list of [`PlacedObject`]s over the scenery ([`SceneGeometry`]), so a test can render "the
//!   world with this object at that pose" or "the world seen from a perturbed rig".
//! * **Sensors** ([`SensorRig`]): the real calibrations of the Waymo sample frame (five cameras, five
//!   LiDARs), images scaled by `--scale`. LiDARs are ray cast into Waymo range images with the
//!   decoder's own beam geometry; TOP sweeps over 0.1 s with a per-pixel pose image.
//! * **Segment** ([`generate_segment`]): a real Waymo v1 TFRecord plus the truth, deterministic in
//!   the seed (same seed, same bytes).
//!
//! ## Truth layout
//!
//! `DIR/<segment>.truth/` holds `segment.json` (seed, `global_from_world`, the ground plane in the
//! world frame, per frame `world_from_vehicle` and the labels with instance ids) and per frame a
//! folder `frame_NNNN/` with, for each camera `CAM`:
//!
//! | file | content |
//! |---|---|
//! | `CAM_depth.png` | depth along the optical axis of the image as written, uint16 = metres × 256 (0 = sky) |
//! | `CAM_instance.png` | uint16 instance id per pixel (0 = no movable object) |
//! | `CAM_rect_rgb.png`, `CAM_rect_depth.png`, `CAM_rect_instance.png` | the same for the ideal pinhole camera with the same f, c and size (the rectified image) |
//! | `CAM_empty_rgb.png`, `CAM_empty_depth.png` | the image as written and its depth, without movable objects |
//!
//! and `bev_occupancy.png`: uint8 256×256 on 0.4 m cells around the ego in the vehicle frame,
//! row 0 = front (x = +51.2 m), column 0 = left (y = +51.2 m); 0 free ground, 1 static obstacle
//! (between 0.05 and 2.5 m above the ground), 2 movable object footprint.

mod lidar;
mod render;
mod rig;
mod rng;
mod sample_rig;
mod segment;
mod shapes;
mod texture;
mod world;

pub use lidar::{SimulatedLidar, SimulatedReturn};
pub use render::{Lens, SceneGeometry, SurfaceHit, cast, render};
pub use rig::{RigLidar, SensorRig};
pub use rng::Rng;
pub use segment::{
    BEV_CELL_M, BEV_CELLS, FrameSim, LabelTruth, SegmentOutput, SynthConfig, SynthError, bev_occupancy,
    frame_proto, generate_segment, segment_name, simulate_frame,
};
pub use shapes::{Primitive, Shape};
pub use texture::Material;
pub use world::{ObjectKind, PlacedObject, World};
