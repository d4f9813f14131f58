//! Points and vectors tagged with their frame.

use crate::frame::Frame;
use glam::DVec3;
use std::marker::PhantomData;
use std::ops::{Add, Mul, Neg, Sub};

/// A position in frame `F` (metres).
#[derive(Clone, Copy, PartialEq, Default)]
pub struct Point3<F: Frame> {
    /// Raw coordinates; frame-tag-free escape hatch.
    pub coords: DVec3,
    _frame: PhantomData<F>,
}

/// A displacement or direction in frame `F`. Rigid transforms rotate it but never translate it.
#[derive(Clone, Copy, PartialEq, Default)]
pub struct Vector3<F: Frame> {
    /// Raw components; frame-tag-free escape hatch.
    pub coords: DVec3,
    _frame: PhantomData<F>,
}

impl<F: Frame> Point3<F> {
    /// The point at `(x, y, z)` in frame `F`.
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_coords(DVec3::new(x, y, z))
    }
    /// The point whose coordinates in `F` are `coords`.
    pub const fn from_coords(coords: DVec3) -> Self {
        Self { coords, _frame: PhantomData }
    }
    /// The origin of frame `F`.
    pub const fn origin() -> Self {
        Self::from_coords(DVec3::ZERO)
    }
    /// x coordinate.
    pub fn x(&self) -> f64 {
        self.coords.x
    }
    /// y coordinate.
    pub fn y(&self) -> f64 {
        self.coords.y
    }
    /// z coordinate.
    pub fn z(&self) -> f64 {
        self.coords.z
    }
    /// The vector from the origin of `F` to this point.
    pub fn to_vector(self) -> Vector3<F> {
        Vector3::from_coords(self.coords)
    }
    /// Euclidean distance to `other`.
    pub fn distance(self, other: Self) -> f64 {
        (self - other).norm()
    }
    /// Whether all coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.coords.is_finite()
    }
}

impl<F: Frame> Vector3<F> {
    /// The vector `(x, y, z)` in frame `F`.
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_coords(DVec3::new(x, y, z))
    }
    /// The vector whose components in `F` are `coords`.
    pub const fn from_coords(coords: DVec3) -> Self {
        Self { coords, _frame: PhantomData }
    }
    /// Euclidean length.
    pub fn norm(&self) -> f64 {
        self.coords.length()
    }
    /// Squared Euclidean length (no square root: for comparisons).
    pub fn norm_squared(&self) -> f64 {
        self.coords.length_squared()
    }
    /// Dot product.
    pub fn dot(&self, other: Self) -> f64 {
        self.coords.dot(other.coords)
    }
    /// Cross product.
    pub fn cross(&self, other: Self) -> Self {
        Self::from_coords(self.coords.cross(other.coords))
    }
    /// The unit vector along `self`, or `None` for a zero or non-finite vector.
    pub fn try_normalize(&self) -> Option<Self> {
        self.coords.try_normalize().map(Self::from_coords)
    }
}

impl<F: Frame> std::fmt::Debug for Point3<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Point3<{}>({}, {}, {})", F::NAME, self.coords.x, self.coords.y, self.coords.z)
    }
}

impl<F: Frame> std::fmt::Debug for Vector3<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Vector3<{}>({}, {}, {})", F::NAME, self.coords.x, self.coords.y, self.coords.z)
    }
}

impl<F: Frame> Sub for Point3<F> {
    type Output = Vector3<F>;
    fn sub(self, rhs: Self) -> Vector3<F> {
        Vector3::from_coords(self.coords - rhs.coords)
    }
}

impl<F: Frame> Add<Vector3<F>> for Point3<F> {
    type Output = Point3<F>;
    fn add(self, rhs: Vector3<F>) -> Point3<F> {
        Point3::from_coords(self.coords + rhs.coords)
    }
}

impl<F: Frame> Sub<Vector3<F>> for Point3<F> {
    type Output = Point3<F>;
    fn sub(self, rhs: Vector3<F>) -> Point3<F> {
        Point3::from_coords(self.coords - rhs.coords)
    }
}

impl<F: Frame> Add for Vector3<F> {
    type Output = Vector3<F>;
    fn add(self, rhs: Self) -> Self {
        Self::from_coords(self.coords + rhs.coords)
    }
}

impl<F: Frame> Sub for Vector3<F> {
    type Output = Vector3<F>;
    fn sub(self, rhs: Self) -> Self {
        Self::from_coords(self.coords - rhs.coords)
    }
}

impl<F: Frame> Neg for Vector3<F> {
    type Output = Vector3<F>;
    fn neg(self) -> Self {
        Self::from_coords(-self.coords)
    }
}

impl<F: Frame> Mul<f64> for Vector3<F> {
    type Output = Vector3<F>;
    fn mul(self, rhs: f64) -> Self {
        Self::from_coords(self.coords * rhs)
    }
}
