//! LiDAR returns in the vehicle frame, as every stage that reads them takes them: one point with
//! its channels ([`LidarPoint`]), or the positions alone as f32 columns ([`PointColumns`]).

use crate::names::{CameraName, LaserName};
use ringaug_geometry::{Point3, Vehicle};

/// Where a LiDAR point lands in a camera image (Waymo's camera-projection channels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraProjection {
    /// The camera.
    pub camera: CameraName,
    /// Column (px).
    pub x: i32,
    /// Row (px).
    pub y: i32,
}

/// One LiDAR return in the vehicle frame of the frame pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LidarPoint {
    /// Position (m).
    pub position: Point3<Vehicle>,
    /// Measured range from the sensor (m).
    pub range: f32,
    /// Raw intensity.
    pub intensity: f32,
    /// Raw elongation.
    pub elongation: f32,
    /// Inside a no-label zone (channel 3 == 1.0).
    pub in_no_label_zone: bool,
    /// Which LiDAR.
    pub laser: LaserName,
    /// 0 for the first return, 1 for the second.
    pub return_index: u8,
    /// Range-image row.
    pub row: u16,
    /// Range-image column.
    pub col: u16,
    /// Up to two camera projections.
    pub camera_projections: [Option<CameraProjection>; 2],
}

/// Point positions (vehicle frame, m) as f32 columns: the compact layout that per-point passes
/// over a whole frame stream through (12 bytes a point; f32 keeps ~10 µm at 100 m).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointColumns {
    /// x (m).
    pub x: Vec<f32>,
    /// y (m).
    pub y: Vec<f32>,
    /// z (m).
    pub z: Vec<f32>,
}

impl PointColumns {
    /// The columns of `positions`.
    pub fn from_positions(positions: &[Point3<Vehicle>]) -> Self {
        positions.iter().copied().collect()
    }

    /// The columns of the points' positions.
    pub fn from_points(points: &[LidarPoint]) -> Self {
        points.iter().map(|p| p.position).collect()
    }

    /// Number of points.
    #[inline]
    pub fn len(&self) -> usize {
        self.x.len().min(self.y.len()).min(self.z.len())
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `i` (f64).
    #[inline]
    pub fn position(&self, i: usize) -> Point3<Vehicle> {
        Point3::new(f64::from(self.x[i]), f64::from(self.y[i]), f64::from(self.z[i]))
    }
}

impl FromIterator<Point3<Vehicle>> for PointColumns {
    fn from_iter<I: IntoIterator<Item = Point3<Vehicle>>>(iter: I) -> Self {
        let iter = iter.into_iter();
        let n = iter.size_hint().0;
        let mut c = Self { x: Vec::with_capacity(n), y: Vec::with_capacity(n), z: Vec::with_capacity(n) };
        for p in iter {
            c.x.push(p.x() as f32);
            c.y.push(p.y() as f32);
            c.z.push(p.z() as f32);
        }
        c
    }
}
