//! # ringaug decompose
//!
//! Takes Waymo segments apart once, offline, into the **scene database** and the **object
//! database** (paper section "Decomposition Process"), for the five-camera ring.
//!
//! ## Concepts
//!
//! Per frame, all five cameras, in parallel:
//! 1. **Rectify** ([`rectify`]): each camera resampled to an ideal pinhole at the working
//!    resolution (default 800 px wide); distortion is gone from here on and each camera's
//!    intrinsics follow its own resize.
//! 2. **Dense depth** ([`depth`]): IP-Basic-style completion of all LiDAR points, with the ground
//!    plane below the horizon; or imported.
//! 3. **Ground plane**: RANSAC on LiDAR ground points (`ringaug-freespace`), with a fallback.
//! 4. **Object masks** ([`masks`]): LiDAR points inside each 3D box say the object is seen;
//!    pixels whose depth point lies inside the box form its mask; near the mask's edge (and on
//!    rays through the box's lowest half metre, where feet and wheels get the ground's depth)
//!    each pixel goes to the side, object or not, whose nearby LiDAR returns look most like it,
//!    then colour decides the last two pixels; Waymo's panoptic masks where a frame has them; or
//!    imported.
//! 5. **Object point models** ([`objects`]): masked pixels back-projected, edge depths rectified
//!    with LiDAR anchors (paper eq. 1–2), points without a neighbour on their surface dropped,
//!    silhouette colours taken from the interior, fused across cameras, stored in the box frame
//!    with colours, per-point footprints and source pixels (from which the renderer's mesh is
//!    rebuilt); quality filters (depth, truncation, occlusion, the share of the box hidden by
//!    nearer surfaces over every camera, points), figures kept.
//! 6. **Empty scenes** ([`empty`], [`fill`]): where a nearby frame of the segment saw the
//!    background behind a removed object, its pixels (a surface point of that frame's static
//!    scene that reprojects onto the pixel); elsewhere the masks inpainted and depth from the
//!    background column fill and the ground plane (paper eq. 3–4); only the changed rectangle is
//!    stored, with a per-pixel record of which it was.
//! 7. **Sparse supervision**: per track only its closest frame, plus k% fully annotated segments,
//!    recorded as flags.
//! 8. **Storage** ([`db`]): few large pack files with standard encodings, JSON indexes,
//!    checksums, atomic writes, resumable by segment.

pub mod build;
pub mod config;
mod cut;
pub mod depth;
pub mod empty;
pub mod fill;
pub mod grid;
mod hash;
pub mod masks;
pub mod objects;
pub mod products;
pub mod rectify;
#[cfg(test)]
mod testing;

pub use build::{
    BuildError, FrameSource, Progress, Stages, V1Source, already_built, build_segment, build_segment_from,
    process_frame,
};
pub use config::BuildConfig;
pub use ringaug_db::{DbInfo, info};
