//! # ringaug freespace
//!
//! Where may an object be placed? This crate answers it per frame with a 360° bird's-eye-view
//! map built from the LiDAR, the ground plane and the labels, as in the paper's "Scene
//! freespace generation" (Waymo-Ring setting: r_fs = 0.4 m, 256 × 256), and it fits the ground
//! plane that the map, the empty scenes and the ground attachment of placed objects share.
//!
//! ## Concepts
//!
//! * **Ground plane** ([`ground`]): `a·x + b·y + c·z + d = 0` in the vehicle frame, unit normal,
//!   `c > 0`, fitted by seeded RANSAC on low LiDAR points outside labelled boxes and refined by
//!   least squares. When the fit fails it returns the flat plane z = 0 with `fallback = true`,
//!   never an error: a frame is still usable, and the flag says how much to trust it.
//! * **Grid** ([`Grid`]): `cells × cells` cells of `cell_m` (256 × 0.4 m = ±51.2 m) centred on
//!   the vehicle origin, in the synthetic truth's orientation: row 0 is the front
//!   (x = +51.2 m), column 0 the left (y = +51.2 m); the centre of cell (r, c) is
//!   x = 51.2 − (r + ½)·0.4, y = 51.2 − (c + ½)·0.4.
//! * **Raw classification** ([`RawGrid`], [`RawState`]): every return is measured against the
//!   ground plane. Within ±`ground_tolerance_m` it is ground; between `obstacle_min_height_m`
//!   and `obstacle_max_height_m` it is an obstacle; up to `overhang_max_height_m` it is an
//!   obstacle only in a cell without ground returns (the upper part of a wall whose foot a
//!   vehicle hides, but not a canopy over seen ground); anything else (noise below the ground,
//!   the band between ground and obstacle, higher returns) is ignored. A cell with an obstacle
//!   return is `Obstacle`, else with a ground return `Ground`, else `Unknown`. Returns inside labelled
//!   *movable* objects (vehicles, pedestrians, cyclists; boxes grown by `box_margin_m`) are not
//!   obstacles: the object's footprint counts as ground ([`FootprintMode::Ground`], the map of
//!   the empty scene, where these objects are removed; in raw scenes the collision filter keeps
//!   new objects off them) or, as a setting, as occupied ([`FootprintMode::Occupied`]; not grown
//!   like an observed obstacle).
//! * **Polar completion** ([`FreespaceBuilder::complete`]): LiDAR leaves most far cells empty,
//!   and the gaps lie along rays from the sensor. The raw grid is resampled into polar bins about
//!   the vehicle origin over the whole 360° (`angle_bins` × `radial_step_m`); walking each ray
//!   outward, an unknown bin takes the state of the previous bin, and the state before the first
//!   bin is invalid (the ego stands there), as in the paper. Ground seen before an obstacle stays
//!   free up to it; everything behind an obstacle, and everything before the first ground
//!   return, stays invalid. Two guards the paper does not have: a movable footprint is free but
//!   is no observation of what lies behind it (the ray carries what it had before the object, at
//!   most `max_fill_gap_m` into its shadow), and free ground is carried at most `max_fill_gap_m`, and at most `max_fill_gap_ratio` × its
//!   range, past the last observation (rings are dense near the sensor, so a long gap close by
//!   means something hid the ground). Without them
//!   a van's LiDAR shadow, which hides the lower part of a wall, is filled as free straight
//!   through the building. Back in Cartesian, every unknown cell reads the bin of its centre, so
//!   the map has no gaps, and every observed cell keeps its observation.
//! * **Camera visibility** ([`VisibilityMask`]): objects are rendered into the cameras, so a cell
//!   no camera sees (on the Waymo ring, the rear ~130°) can never be used. A cell is visible when
//!   the ground point above its centre projects inside some camera's image through the
//!   distortion model. The rig is fixed on the vehicle: compute the mask once per rig.
//! * **Multi-frame evidence** ([`history`]): a frame's map classifies its own returns together
//!   with the *static* returns of its neighbours in the segment (outside every movable box of
//!   their own frame), moved into its vehicle frame by the poses: ground a car hides in this
//!   frame but another frame saw is observed ground. [`HistoryWindow`] streams a segment and
//!   hands each frame out with its neighbours' evidence once they are read. Both the own and the
//!   lent returns are thinned to a few per cell and band (the classification only asks whether a
//!   cell has enough), about 2% of a frame's points.
//! * **Final map** ([`FreespaceMap`], [`CellState`]): 0 `Invalid` (seen, not free), 1 `Valid`
//!   (seen and free: placement samples these), 2 `HiddenInvalid`, 3 `HiddenFree` (no camera sees
//!   it; kept so the 360° result is not lost). Stored as an 8-bit grey PNG with exactly these
//!   values ([`FreespaceMap::to_png_bytes`]); [`render_png`] draws a colour view.
//!
//! ## Why precision over recall
//!
//! Objects are later placed only where the map says `Valid`. A wrong free cell puts a car inside
//! a building or a tree trunk, which teaches the detector nonsense; a wrong invalid cell only
//! loses one of thousands of candidate positions. Every choice leans that way: an obstacle
//! return beats any number of ground returns, observed obstacles grow by
//! `obstacle_dilation_cells`, completion starts invalid, polar bins wider than a cell keep the
//! obstacle among their cells, and hidden cells are never valid. The map says where an object's
//! *reference point* may go: a sampler placing a 4.5 m car must still keep its whole footprint on
//! valid cells (or rely on the collision filter).
//!
//! ## Use
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use ringaug_decode::{FrameReader, PointColumns, ReaderOptions, movable_boxes, point_positions};
//! use ringaug_freespace::{FreespaceBuilder, FreespaceConfig, GroundConfig, fit_ground};
//! let (fs_cfg, ground_cfg) = (FreespaceConfig::default(), GroundConfig::default());
//! let mut builder = None;
//! for frame in FrameReader::open("segment.tfrecord".as_ref(), ReaderOptions::default())? {
//!     let frame = frame?;
//!     let points = PointColumns::from_positions(&point_positions(&frame)?);
//!     let all_boxes: Vec<_> = frame.labels.iter().map(|l| l.box3).collect();
//!     let ground = fit_ground(&points, &all_boxes, &ground_cfg);
//!     let cameras: Vec<_> = frame.cameras.values().map(|c| c.model).collect();
//!     let builder = match &mut builder {
//!         Some(b) => b,
//!         None => builder.insert(FreespaceBuilder::for_rig(&fs_cfg, &cameras, &ground)?),
//!     };
//!     let map = builder.build(&points, &ground, &movable_boxes(&frame.labels));
//!     let png = map.to_png_bytes()?;
//! #   let _ = png;
//! }
//! # Ok(()) }
//! ```

mod boxes;
pub mod config;
mod error;
pub mod ground;
pub mod history;
mod map;
mod png;

pub use config::{ConfigError, FootprintMode, FreespaceConfig, GroundConfig};
pub use error::FreespaceError;
pub use ground::{GroundPlane, PointSet, VehiclePosition, fit_ground};
pub use history::{FrameInput, HistoryRule, HistoryWindow, ReadyFrame, StaticEvidence};
pub use map::{
    BuilderCache, CellState, FreespaceBuilder, FreespaceMap, Grid, RawGrid, RawState, VisibilityMask,
};
pub use png::{RENDER_PX_PER_CELL, render_png, render_png_bytes, render_png_scaled, state_colour};
