//! # ringaug geometry
//!
//! Everything in ringaug lives in the **Waymo vehicle frame** (x forward, y left, z up, metres,
//! radians). Cameras, LiDARs and boxes are views of it. This crate makes that explicit in the types.
//!
//! ## Concepts
//!
//! * **Frames are types.** [`Point3<F>`] and [`Vector3<F>`] carry a zero-sized frame tag `F`
//!   ([`Vehicle`], [`Global`], [`WaymoCamera`], [`OpenCvCamera`], [`LidarSensor`], [`BoxFrame`]).
//!   A point in one frame cannot be used as a point in another by mistake.
//! * **Points are not vectors.** A rigid transform moves a point by rotation *and* translation,
//!   a vector by rotation only. `Point − Point = Vector`, `Point + Vector = Point`.
//! * **Transforms are named `dst_from_src`.** [`Rigid3<Dst, Src>`] maps `Src` coordinates to
//!   `Dst` coordinates with column vectors: `p_dst = dst_from_src * p_src`. Composition only
//!   type-checks when the frames cancel: `a_from_b * b_from_c` is an `a_from_c`.
//! * **Two camera frames.** Waymo's camera frame has x along the optical axis, y left, z up.
//!   OpenCV's has x right, y down, z along the optical axis. [`opencv_from_waymo_camera`] is the
//!   fixed rotation between them; pinhole intrinsics (`cam2img`) always act on the OpenCV frame.
//! * **Camera models.** [`WaymoCameraModel`] is Waymo's calibration: a pinhole with OpenCV
//!   Brown–Conrady distortion (k1, k2, p1, p2, k3), projected exactly as Waymo's own tools do,
//!   including the 0.8–1.2 radial-factor guard, and unprojected by fixed-point iteration.
//!   [`PinholeCamera`] is an ideal, distortion-free camera used after rectification.
//! * **Boxes.** [`Box3`] is Waymo's 3D box (geometric centre, length along the heading, width,
//!   height, heading about +z). It converts to mmdet3d's bottom-centre convention
//!   ([`MmdetBox`]) and to nuScenes' (w, l, h) + quaternion convention ([`NuScenesBox`]), and
//!   offers corners, the BEV polygon, point-in-box tests, and rotated BEV and 3D IoU.
//!
//! Pixel coordinates follow Waymo and OpenCV: (0, 0) is the top-left corner of the first pixel,
//! so pixel centres sit at `i + 0.5`.

mod boxes;
mod camera;
mod frame;
mod point;
mod polygon;
mod transform;

pub use boxes::{Box3, MmdetBox, NuScenesBox, normalize_angle, slab_interval};
pub use camera::{
    CameraError, CameraModel, DistortionIntrinsics, PinholeCamera, PinholeIntrinsics, Pixel, Projection,
    WaymoCameraModel, opencv_from_waymo_camera,
};
pub use frame::{
    BoxFrame, Frame, Global, LidarSensor, MovedVehicle, OpenCvCamera, Vehicle, WaymoCamera, World,
};
pub use point::{Point3, Vector3};
pub use polygon::{convex_clip, convex_hull, convex_intersection_area, polygon_area};
pub use transform::{Rigid3, TransformError};

/// Re-exported so callers can build rotations without naming glam themselves.
pub use glam::{DMat3, DVec2, DVec3};
