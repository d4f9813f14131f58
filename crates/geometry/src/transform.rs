//! Rigid transforms between typed frames.

use crate::frame::Frame;
use crate::point::{Point3, Vector3};
use glam::{DMat3, DVec3};
use std::marker::PhantomData;
use std::ops::Mul;

/// Why a matrix could not be read as a rigid transform.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TransformError {
    /// The matrix has the wrong number of entries.
    #[error("expected 16 values for a 4x4 transform, got {0}")]
    WrongLength(usize),
    /// A value is NaN or infinite.
    #[error("transform has a non-finite value")]
    NonFinite,
    /// The last row is not (0, 0, 0, 1).
    #[error("transform's last row is {0:?}, not [0, 0, 0, 1]")]
    NotAffine([f64; 4]),
    /// The rotation block is not orthonormal with determinant +1.
    #[error(
        "rotation block is not a proper rotation (|RᵀR − I| = {orthogonality_error:.2e}, det = {det:.6})"
    )]
    NotRotation {
        /// Largest absolute entry of RᵀR − I.
        orthogonality_error: f64,
        /// Determinant of the rotation block.
        det: f64,
    },
}

/// A rigid motion (rotation then translation) mapping coordinates in `Src` to coordinates in
/// `Dst`: `p_dst = rotation · p_src + translation`. Name values `dst_from_src`.
#[derive(Clone, Copy, PartialEq)]
pub struct Rigid3<Dst: Frame, Src: Frame> {
    rotation: DMat3,
    translation: DVec3,
    _frames: PhantomData<(Dst, Src)>,
}

impl<Dst: Frame, Src: Frame> std::fmt::Debug for Rigid3<Dst, Src> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct(&format!("Rigid3<{}_from_{}>", Dst::NAME, Src::NAME))
            .field("rotation", &self.rotation)
            .field("translation", &self.translation)
            .finish()
    }
}

/// Tolerance on |RᵀR − I| when reading a calibration matrix: real Waymo extrinsics are
/// orthonormal to about 1e-7.
const ROTATION_TOLERANCE: f64 = 1e-4;

impl<Dst: Frame, Src: Frame> Rigid3<Dst, Src> {
    /// The identity between two frames that coincide.
    pub fn identity() -> Self {
        Self::from_parts(DMat3::IDENTITY, DVec3::ZERO)
    }

    /// Build from a rotation matrix and a translation (not checked: use
    /// [`Rigid3::try_from_row_major`] for data from files).
    pub fn from_parts(rotation: DMat3, translation: DVec3) -> Self {
        Self { rotation, translation, _frames: PhantomData }
    }

    /// A rotation about +z by `yaw` (rad) followed by `translation`.
    pub fn from_yaw_translation(yaw: f64, translation: DVec3) -> Self {
        Self::from_parts(DMat3::from_rotation_z(yaw), translation)
    }

    /// Read a row-major 4×4 homogeneous matrix (Waymo's `Transform.transform`), checking that
    /// it is a proper rigid motion. The rotation block is re-orthonormalised.
    pub fn try_from_row_major(values: &[f64]) -> Result<Self, TransformError> {
        if values.len() != 16 {
            return Err(TransformError::WrongLength(values.len()));
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err(TransformError::NonFinite);
        }
        let last = [values[12], values[13], values[14], values[15]];
        if last.iter().zip([0.0, 0.0, 0.0, 1.0]).any(|(a, b)| (a - b).abs() > 1e-9) {
            return Err(TransformError::NotAffine(last));
        }
        let rotation = DMat3::from_cols(
            DVec3::new(values[0], values[4], values[8]),
            DVec3::new(values[1], values[5], values[9]),
            DVec3::new(values[2], values[6], values[10]),
        );
        let gram = rotation.transpose() * rotation - DMat3::IDENTITY;
        let orthogonality_error = gram.to_cols_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let det = rotation.determinant();
        if orthogonality_error > ROTATION_TOLERANCE || (det - 1.0).abs() > ROTATION_TOLERANCE {
            return Err(TransformError::NotRotation { orthogonality_error, det });
        }
        let translation = DVec3::new(values[3], values[7], values[11]);
        Ok(Self::from_parts(rotation, translation))
    }

    /// The row-major 4×4 homogeneous matrix, as Waymo stores it.
    pub fn to_row_major(&self) -> [f64; 16] {
        let r = self.rotation;
        let t = self.translation;
        [
            r.x_axis.x, r.y_axis.x, r.z_axis.x, t.x, //
            r.x_axis.y, r.y_axis.y, r.z_axis.y, t.y, //
            r.x_axis.z, r.y_axis.z, r.z_axis.z, t.z, //
            0.0, 0.0, 0.0, 1.0,
        ]
    }

    /// The 4×4 matrix as rows, for JSON export.
    pub fn to_rows(&self) -> [[f64; 4]; 4] {
        let m = self.to_row_major();
        [
            [m[0], m[1], m[2], m[3]],
            [m[4], m[5], m[6], m[7]],
            [m[8], m[9], m[10], m[11]],
            [m[12], m[13], m[14], m[15]],
        ]
    }

    /// The rotation block.
    pub fn rotation(&self) -> DMat3 {
        self.rotation
    }

    /// The translation: the position of `Src`'s origin in `Dst`.
    pub fn translation(&self) -> DVec3 {
        self.translation
    }

    /// The position of `Src`'s origin expressed in `Dst`.
    pub fn origin(&self) -> Point3<Dst> {
        Point3::from_coords(self.translation)
    }

    /// Yaw of `Src`'s x axis in `Dst`: `atan2(R10, R00)`.
    pub fn yaw(&self) -> f64 {
        self.rotation.x_axis.y.atan2(self.rotation.x_axis.x)
    }

    /// Map a point from `Src` to `Dst`.
    pub fn transform_point(&self, p: Point3<Src>) -> Point3<Dst> {
        Point3::from_coords(self.rotation * p.coords + self.translation)
    }

    /// Map a vector from `Src` to `Dst` (rotation only).
    pub fn transform_vector(&self, v: Vector3<Src>) -> Vector3<Dst> {
        Vector3::from_coords(self.rotation * v.coords)
    }

    /// The inverse motion, `src_from_dst`.
    pub fn inverse(&self) -> Rigid3<Src, Dst> {
        let rt = self.rotation.transpose();
        Rigid3::from_parts(rt, -(rt * self.translation))
    }

    /// Compose: `self` is `dst_from_mid`, `mid_from_src` maps into `Mid`; the result is
    /// `dst_from_src`. Same as `self * mid_from_src`.
    pub fn then_from<Inner: Frame>(&self, mid_from_src: &Rigid3<Src, Inner>) -> Rigid3<Dst, Inner> {
        Rigid3::from_parts(
            self.rotation * mid_from_src.rotation,
            self.rotation * mid_from_src.translation + self.translation,
        )
    }

    /// Reinterpret the frame tags: an explicit escape hatch for frames that coincide by
    /// construction (e.g. a perturbed vehicle frame).
    pub fn cast_frames<D2: Frame, S2: Frame>(&self) -> Rigid3<D2, S2> {
        Rigid3::from_parts(self.rotation, self.translation)
    }
}

impl<A: Frame, B: Frame, C: Frame> Mul<Rigid3<B, C>> for Rigid3<A, B> {
    type Output = Rigid3<A, C>;
    fn mul(self, rhs: Rigid3<B, C>) -> Rigid3<A, C> {
        self.then_from(&rhs)
    }
}

impl<A: Frame, B: Frame> Mul<Point3<B>> for Rigid3<A, B> {
    type Output = Point3<A>;
    fn mul(self, rhs: Point3<B>) -> Point3<A> {
        self.transform_point(rhs)
    }
}

impl<A: Frame, B: Frame> Mul<Vector3<B>> for Rigid3<A, B> {
    type Output = Vector3<A>;
    fn mul(self, rhs: Vector3<B>) -> Vector3<A> {
        self.transform_vector(rhs)
    }
}
