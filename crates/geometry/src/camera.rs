//! Camera models: Waymo's distorted pinhole and an ideal pinhole.

use crate::frame::{OpenCvCamera, Vehicle, WaymoCamera};
use crate::point::{Point3, Vector3};
use crate::transform::Rigid3;
use glam::{DMat3, DVec3};

/// Why a calibration cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    /// `CameraCalibration.intrinsic` does not hold the 9 values [f_u, f_v, c_u, c_v, k1, k2, p1, p2, k3].
    #[error("expected 9 intrinsic values [f_u, f_v, c_u, c_v, k1, k2, p1, p2, k3], got {0}")]
    WrongIntrinsicCount(usize),
    /// An intrinsic is NaN or infinite, or a focal length is not positive.
    #[error("invalid intrinsics: {0}")]
    InvalidIntrinsics(String),
    /// Width or height is zero or negative.
    #[error("invalid image size {width}x{height}")]
    InvalidSize {
        /// Width in pixels as read.
        width: i64,
        /// Height in pixels as read.
        height: i64,
    },
}

/// A sub-pixel image position. (0, 0) is the top-left corner of the first pixel.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Pixel {
    /// Column coordinate (px), growing to the right.
    pub u: f64,
    /// Row coordinate (px), growing downwards.
    pub v: f64,
}

impl Pixel {
    /// The pixel position `(u, v)`.
    pub const fn new(u: f64, v: f64) -> Self {
        Self { u, v }
    }
}

/// Result of projecting a camera-frame point through [`WaymoCameraModel`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// The point is at or behind the image plane (x_cam ≤ 0).
    Behind,
    /// The radial distortion factor left Waymo's trusted range [0.8, 1.2]: the model is not
    /// valid that far off axis.
    OutsideDistortionRange,
    /// A valid image position (it may still lie outside the image rectangle).
    Pixel(Pixel),
}

/// Waymo's camera intrinsics: pinhole plus OpenCV Brown–Conrady distortion, in the order
/// Waymo stores them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DistortionIntrinsics {
    /// Focal length along u (px).
    pub f_u_px: f64,
    /// Focal length along v (px).
    pub f_v_px: f64,
    /// Principal point u (px).
    pub c_u_px: f64,
    /// Principal point v (px).
    pub c_v_px: f64,
    /// Radial coefficient k1.
    pub k1: f64,
    /// Radial coefficient k2.
    pub k2: f64,
    /// Tangential coefficient p1.
    pub p1: f64,
    /// Tangential coefficient p2.
    pub p2: f64,
    /// Radial coefficient k3.
    pub k3: f64,
}

impl DistortionIntrinsics {
    /// Read Waymo's 9-value `intrinsic` list.
    pub fn from_waymo(values: &[f64]) -> Result<Self, CameraError> {
        let [f_u_px, f_v_px, c_u_px, c_v_px, k1, k2, p1, p2, k3] = values else {
            return Err(CameraError::WrongIntrinsicCount(values.len()));
        };
        let intr = Self {
            f_u_px: *f_u_px,
            f_v_px: *f_v_px,
            c_u_px: *c_u_px,
            c_v_px: *c_v_px,
            k1: *k1,
            k2: *k2,
            p1: *p1,
            p2: *p2,
            k3: *k3,
        };
        if values.iter().any(|v| !v.is_finite()) {
            return Err(CameraError::InvalidIntrinsics(format!("non-finite value in {values:?}")));
        }
        if intr.f_u_px <= 0.0 || intr.f_v_px <= 0.0 {
            return Err(CameraError::InvalidIntrinsics(format!(
                "focal lengths must be positive, got f_u={} f_v={}",
                intr.f_u_px, intr.f_v_px
            )));
        }
        Ok(intr)
    }

    /// Waymo's 9-value `intrinsic` list.
    pub fn to_waymo(&self) -> [f64; 9] {
        [self.f_u_px, self.f_v_px, self.c_u_px, self.c_v_px, self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    fn radial(&self, r2: f64) -> f64 {
        1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
    }

    fn tangential(&self, u: f64, v: f64, r2: f64) -> (f64, f64) {
        (
            2.0 * self.p1 * u * v + self.p2 * (r2 + 2.0 * u * u),
            self.p1 * (r2 + 2.0 * v * v) + 2.0 * self.p2 * u * v,
        )
    }

    /// Distort normalised coordinates. Returns `None` when the radial factor leaves [0.8, 1.2].
    pub fn distort(&self, u_n: f64, v_n: f64) -> Option<(f64, f64)> {
        let r2 = u_n * u_n + v_n * v_n;
        let d = self.radial(r2);
        if !(0.8..=1.2).contains(&d) {
            return None;
        }
        let (du, dv) = self.tangential(u_n, v_n, r2);
        Some((u_n * d + du, v_n * d + dv))
    }

    /// Invert [`Self::distort`] by fixed-point iteration (as Waymo does, at most 20 rounds;
    /// stops early once the update is below 1e-12).
    pub fn undistort(&self, u_d: f64, v_d: f64) -> (f64, f64) {
        let (mut u, mut v) = (u_d, v_d);
        for _ in 0..20 {
            let r2 = u * u + v * v;
            let d = self.radial(r2);
            let (du, dv) = self.tangential(u, v, r2);
            let (nu, nv) = ((u_d - du) / d, (v_d - dv) / d);
            let step = (nu - u).abs().max((nv - v).abs());
            (u, v) = (nu, nv);
            if step < 1e-12 {
                break;
            }
        }
        (u, v)
    }

    /// The same intrinsics for an image scaled by `factor` in both directions.
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            f_u_px: self.f_u_px * factor,
            f_v_px: self.f_v_px * factor,
            c_u_px: self.c_u_px * factor,
            c_v_px: self.c_v_px * factor,
            ..*self
        }
    }
}

/// One Waymo camera: intrinsics with distortion, image size, and `vehicle_from_camera`
/// (Waymo's `CameraCalibration.extrinsic`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaymoCameraModel {
    /// Intrinsics for the image as stored.
    pub intrinsics: DistortionIntrinsics,
    /// Image width (px).
    pub width_px: u32,
    /// Image height (px).
    pub height_px: u32,
    /// Camera pose in the vehicle frame.
    pub vehicle_from_camera: Rigid3<Vehicle, WaymoCamera>,
}

impl WaymoCameraModel {
    /// Build from Waymo's calibration fields, validating them.
    pub fn new(
        intrinsic: &[f64],
        vehicle_from_camera: Rigid3<Vehicle, WaymoCamera>,
        width: i64,
        height: i64,
    ) -> Result<Self, CameraError> {
        let intrinsics = DistortionIntrinsics::from_waymo(intrinsic)?;
        let (Ok(width_px), Ok(height_px)) = (u32::try_from(width), u32::try_from(height)) else {
            return Err(CameraError::InvalidSize { width, height });
        };
        if width_px == 0 || height_px == 0 {
            return Err(CameraError::InvalidSize { width, height });
        }
        Ok(Self { intrinsics, width_px, height_px, vehicle_from_camera })
    }

    /// `camera_from_vehicle`, the inverse of the extrinsic.
    pub fn camera_from_vehicle(&self) -> Rigid3<WaymoCamera, Vehicle> {
        self.vehicle_from_camera.inverse()
    }

    /// Project a point given in this camera's frame.
    pub fn project_camera_point(&self, p: Point3<WaymoCamera>) -> Projection {
        if p.x() <= 0.0 {
            return Projection::Behind;
        }
        let (u_n, v_n) = (-p.y() / p.x(), -p.z() / p.x());
        let Some((u_d, v_d)) = self.intrinsics.distort(u_n, v_n) else {
            return Projection::OutsideDistortionRange;
        };
        let i = &self.intrinsics;
        Projection::Pixel(Pixel::new(i.f_u_px * u_d + i.c_u_px, i.f_v_px * v_d + i.c_v_px))
    }

    /// Project a vehicle-frame point (method A: the calibration alone, no per-image pose).
    /// `None` when the point is behind the camera or outside the distortion model's range.
    pub fn project(&self, p: Point3<Vehicle>) -> Option<Pixel> {
        match self.project_camera_point(self.camera_from_vehicle() * p) {
            Projection::Pixel(px) => Some(px),
            _ => None,
        }
    }

    /// Whether `px` lies inside the image rectangle `[0, W) × [0, H)`.
    pub fn contains(&self, px: Pixel) -> bool {
        self.in_image(px)
    }

    /// The camera-frame point seen at `px` whose distance along the optical axis is `depth`
    /// (`x_cam = depth`).
    pub fn unproject(&self, px: Pixel, depth: f64) -> Point3<WaymoCamera> {
        let d = self.ray_direction(px);
        Point3::from_coords(d.coords * depth)
    }

    /// The viewing direction through `px` in the camera frame, scaled so that its x is 1.
    pub fn ray_direction(&self, px: Pixel) -> Vector3<WaymoCamera> {
        let i = &self.intrinsics;
        let (u_n, v_n) = i.undistort((px.u - i.c_u_px) / i.f_u_px, (px.v - i.c_v_px) / i.f_v_px);
        Vector3::new(1.0, -u_n, -v_n)
    }

    /// The same camera for an image scaled by `factor` (size rounded to whole pixels).
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            intrinsics: self.intrinsics.scaled(factor),
            width_px: scale_size(self.width_px, factor),
            height_px: scale_size(self.height_px, factor),
            vehicle_from_camera: self.vehicle_from_camera,
        }
    }

    /// Direction of the optical axis in the vehicle frame, as a yaw (rad).
    pub fn yaw(&self) -> f64 {
        self.vehicle_from_camera.yaw()
    }
}

fn scale_size(size: u32, factor: f64) -> u32 {
    // Image sizes are small (< 2^24), so the f64 round-trip is exact.
    let scaled = (f64::from(size) * factor).round().max(1.0);
    if scaled >= f64::from(u32::MAX) { u32::MAX } else { scaled as u32 }
}

/// The fixed rotation from the Waymo camera frame (x forward, y left, z up) to the OpenCV camera
/// frame (x right, y down, z forward): rows (0, −1, 0), (0, 0, −1), (1, 0, 0).
pub fn opencv_from_waymo_camera() -> Rigid3<OpenCvCamera, WaymoCamera> {
    let rows =
        DMat3::from_cols(DVec3::new(0.0, 0.0, 1.0), DVec3::new(-1.0, 0.0, 0.0), DVec3::new(0.0, -1.0, 0.0));
    Rigid3::from_parts(rows, DVec3::ZERO)
}

/// Ideal pinhole intrinsics acting on the OpenCV camera frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeIntrinsics {
    /// Focal length along x (px).
    pub f_x_px: f64,
    /// Focal length along y (px).
    pub f_y_px: f64,
    /// Principal point x (px).
    pub c_x_px: f64,
    /// Principal point y (px).
    pub c_y_px: f64,
}

/// An ideal, distortion-free camera in the OpenCV convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    /// Intrinsics.
    pub intrinsics: PinholeIntrinsics,
    /// Image width (px).
    pub width_px: u32,
    /// Image height (px).
    pub height_px: u32,
    /// Camera pose in the vehicle frame.
    pub vehicle_from_camera: Rigid3<Vehicle, OpenCvCamera>,
}

impl PinholeCamera {
    /// `camera_from_vehicle` (mmdet3d's `lidar2cam` for Waymo, where "LiDAR" = vehicle frame).
    pub fn camera_from_vehicle(&self) -> Rigid3<OpenCvCamera, Vehicle> {
        self.vehicle_from_camera.inverse()
    }

    /// Project a camera-frame point; `None` at or behind the image plane.
    #[inline]
    pub fn project_camera_point(&self, p: Point3<OpenCvCamera>) -> Option<Pixel> {
        if p.z() <= 0.0 {
            return None;
        }
        let i = &self.intrinsics;
        Some(Pixel::new(i.f_x_px * p.x() / p.z() + i.c_x_px, i.f_y_px * p.y() / p.z() + i.c_y_px))
    }

    /// Project a vehicle-frame point; `None` at or behind the image plane.
    pub fn project(&self, p: Point3<Vehicle>) -> Option<Pixel> {
        self.project_camera_point(self.camera_from_vehicle() * p)
    }

    /// The camera-frame point at `px` with depth `z_cam = depth`.
    #[inline]
    pub fn unproject(&self, px: Pixel, depth: f64) -> Point3<OpenCvCamera> {
        let i = &self.intrinsics;
        Point3::new((px.u - i.c_x_px) / i.f_x_px * depth, (px.v - i.c_y_px) / i.f_y_px * depth, depth)
    }

    /// Whether `px` lies inside the image rectangle.
    #[inline]
    pub fn contains(&self, px: Pixel) -> bool {
        self.in_image(px)
    }

    /// `cam2img` as a 4×4 row-major matrix [[f_x,0,c_x,0],[0,f_y,c_y,0],[0,0,1,0],[0,0,0,1]].
    pub fn cam2img(&self) -> [[f64; 4]; 4] {
        let i = &self.intrinsics;
        [
            [i.f_x_px, 0.0, i.c_x_px, 0.0],
            [0.0, i.f_y_px, i.c_y_px, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// Scale the image by `scale`, then crop the window starting at (`crop_x_px`, `crop_y_px`)
    /// of size `width_px × height_px`. The intrinsics follow: f and c scale, c shifts by the crop.
    pub fn resized_cropped(
        &self,
        scale: f64,
        crop_x_px: f64,
        crop_y_px: f64,
        width_px: u32,
        height_px: u32,
    ) -> Self {
        let i = &self.intrinsics;
        Self {
            intrinsics: PinholeIntrinsics {
                f_x_px: i.f_x_px * scale,
                f_y_px: i.f_y_px * scale,
                c_x_px: i.c_x_px * scale - crop_x_px,
                c_y_px: i.c_y_px * scale - crop_y_px,
            },
            width_px,
            height_px,
            vehicle_from_camera: self.vehicle_from_camera,
        }
    }

    /// The ideal pinhole that shares a Waymo camera's pose, focal lengths and principal point
    /// (the natural target of rectification before any resize).
    pub fn from_waymo(cam: &WaymoCameraModel) -> Self {
        let i = &cam.intrinsics;
        Self {
            intrinsics: PinholeIntrinsics {
                f_x_px: i.f_u_px,
                f_y_px: i.f_v_px,
                c_x_px: i.c_u_px,
                c_y_px: i.c_v_px,
            },
            width_px: cam.width_px,
            height_px: cam.height_px,
            vehicle_from_camera: cam.vehicle_from_camera * opencv_from_waymo_camera().inverse(),
        }
    }
}

/// What a rig needs of a camera, whatever its lens: its image size and where a vehicle-frame
/// point lands in its image.
pub trait CameraModel {
    /// Width and height (px).
    fn size_px(&self) -> (u32, u32);
    /// The pixel a vehicle-frame point projects to; `None` behind the camera (or, for a
    /// distorted lens, outside its model's range).
    fn project_vehicle(&self, p: Point3<Vehicle>) -> Option<Pixel>;
    /// Whether `px` lies inside the image rectangle `[0, W) × [0, H)`.
    #[inline]
    fn in_image(&self, px: Pixel) -> bool {
        let (w, h) = self.size_px();
        px.u >= 0.0 && px.v >= 0.0 && px.u < f64::from(w) && px.v < f64::from(h)
    }
    /// Whether the vehicle-frame point `p` lands inside the image.
    fn sees(&self, p: Point3<Vehicle>) -> bool {
        self.project_vehicle(p).is_some_and(|px| self.in_image(px))
    }
}

impl CameraModel for PinholeCamera {
    #[inline]
    fn size_px(&self) -> (u32, u32) {
        (self.width_px, self.height_px)
    }
    fn project_vehicle(&self, p: Point3<Vehicle>) -> Option<Pixel> {
        self.project(p)
    }
}

impl CameraModel for WaymoCameraModel {
    fn size_px(&self) -> (u32, u32) {
        (self.width_px, self.height_px)
    }
    fn project_vehicle(&self, p: Point3<Vehicle>) -> Option<Pixel> {
        self.project(p)
    }
}
