//! Primitives the world is made of (upright cuboids and spheres in the world frame) and their
//! ray intersection, bounds and surface distance.

use crate::texture::Material;
use glam::{DVec2, DVec3};

/// A shape in its own local frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A cuboid with these half extents, centred at the local origin.
    Cuboid {
        /// Half extents along local x, y, z (m).
        half: DVec3,
    },
    /// A sphere of this radius at the local origin.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
}

/// One piece of geometry: a shape, its pose (yaw about z and a position in the world frame),
/// its material, and the instance it belongs to (0 = static scenery).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    /// Geometry.
    pub shape: Shape,
    /// Centre in the world frame (m).
    pub center: DVec3,
    /// Yaw about +z (rad).
    pub yaw: f64,
    /// Surface appearance.
    pub material: Material,
    /// Texture seed.
    pub seed: u64,
    /// 0 for scenery, k for the movable object with instance id k.
    pub instance: u16,
}

/// A ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter (distance when the direction is unit).
    pub t: f64,
    /// Hit point in the primitive's local frame.
    pub local: DVec3,
    /// Outward normal in the local frame.
    pub local_normal: DVec3,
}

impl Primitive {
    /// A world point in the primitive's local frame.
    pub fn local_point(&self, p: DVec3) -> DVec3 {
        let (s, c) = self.yaw.sin_cos();
        let d = p - self.center;
        DVec3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z)
    }

    fn local_dir(&self, v: DVec3) -> DVec3 {
        let (s, c) = self.yaw.sin_cos();
        DVec3::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z)
    }

    /// Rotate a local vector into the world frame.
    pub fn dir_to_world(&self, v: DVec3) -> DVec3 {
        let (s, c) = self.yaw.sin_cos();
        DVec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    }

    /// Nearest intersection with `t > t_min` of the ray `origin + t·dir`.
    pub fn intersect(&self, origin: DVec3, dir: DVec3, t_min: f64) -> Option<Hit> {
        let o = self.local_point(origin);
        let d = self.local_dir(dir);
        match self.shape {
            Shape::Cuboid { half } => {
                let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
                let (mut axis0, mut axis1) = (0usize, 0usize);
                for a in 0..3 {
                    if d[a].abs() < 1e-15 {
                        if o[a].abs() > half[a] {
                            return None;
                        }
                        continue;
                    }
                    let inv = 1.0 / d[a];
                    let (mut ta, mut tb) = ((-half[a] - o[a]) * inv, (half[a] - o[a]) * inv);
                    if ta > tb {
                        std::mem::swap(&mut ta, &mut tb);
                    }
                    if ta > t0 {
                        (t0, axis0) = (ta, a);
                    }
                    if tb < t1 {
                        (t1, axis1) = (tb, a);
                    }
                    if t0 > t1 {
                        return None;
                    }
                }
                let (t, axis) = if t0 > t_min {
                    (t0, axis0)
                } else if t1 > t_min {
                    (t1, axis1)
                } else {
                    return None;
                };
                let local = o + d * t;
                let mut n = DVec3::ZERO;
                n[axis] = local[axis].signum();
                Some(Hit { t, local, local_normal: n })
            }
            Shape::Sphere { radius } => {
                let a = d.length_squared();
                let b = o.dot(d);
                let c = o.length_squared() - radius * radius;
                let disc = b * b - a * c;
                if disc < 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                let t = [(-b - sq) / a, (-b + sq) / a].into_iter().find(|t| *t > t_min)?;
                let local = o + d * t;
                Some(Hit { t, local, local_normal: local / radius })
            }
        }
    }

    /// A sphere enclosing the primitive: (centre, radius).
    pub fn bounding_sphere(&self) -> (DVec3, f64) {
        match self.shape {
            Shape::Cuboid { half } => (self.center, half.length()),
            Shape::Sphere { radius } => (self.center, radius),
        }
    }

    /// Unsigned distance from `p` to the primitive's surface.
    pub fn surface_distance(&self, p: DVec3) -> f64 {
        let q = self.local_point(p);
        match self.shape {
            Shape::Cuboid { half } => {
                let d = q.abs() - half;
                let outside = d.max(DVec3::ZERO).length();
                let inside = d.max_element().min(0.0);
                (outside + inside).abs()
            }
            Shape::Sphere { radius } => (q.length() - radius).abs(),
        }
    }

    /// Whether the world point `p` is inside the primitive.
    pub fn contains(&self, p: DVec3) -> bool {
        let q = self.local_point(p);
        match self.shape {
            Shape::Cuboid { half } => q.x.abs() <= half.x && q.y.abs() <= half.y && q.z.abs() <= half.z,
            Shape::Sphere { radius } => q.length() <= radius,
        }
    }

    /// Whether the vertical line at `xy` passes through the primitive between heights `z0` and
    /// `z1` (world frame).
    pub fn occupies_column(&self, xy: DVec2, z0: f64, z1: f64) -> bool {
        let q = self.local_point(xy.extend(0.0));
        match self.shape {
            Shape::Cuboid { half } => {
                q.x.abs() <= half.x
                    && q.y.abs() <= half.y
                    && self.center.z - half.z <= z1
                    && self.center.z + half.z >= z0
            }
            Shape::Sphere { radius } => {
                let r2 = radius * radius - q.x * q.x - q.y * q.y;
                r2 >= 0.0 && self.center.z - r2.sqrt() <= z1 && self.center.z + r2.sqrt() >= z0
            }
        }
    }
}
