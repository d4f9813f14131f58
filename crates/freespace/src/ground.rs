//! The ground plane: RANSAC on LiDAR ground candidates, refined by least squares, with a
//! flagged flat fallback.
//!
//! The plane is `a·x + b·y + c·z + d = 0` in the vehicle frame with a unit normal `(a, b, c)`
//! pointing up (`c > 0`), so [`GroundPlane::height_above`] is the signed height of a point
//! above the ground. The fit is deterministic: its PRNG is its own, seeded from
//! [`GroundConfig::seed`], and the candidates are visited in input order.

use crate::boxes::BoxIndex;
use crate::config::GroundConfig;
use ringaug_core::{LidarPoint, PointColumns};
use ringaug_geometry::{Box3, DVec3, Point3, Vehicle};

/// Anything with a position in the vehicle frame: slices of them are inputs of [`fit_ground`]
/// ([`LidarPoint`] and `Point3<Vehicle>` implement it).
pub trait VehiclePosition {
    /// The position (m, vehicle frame).
    fn vehicle_position(&self) -> Point3<Vehicle>;
}

impl VehiclePosition for Point3<Vehicle> {
    fn vehicle_position(&self) -> Point3<Vehicle> {
        *self
    }
}

impl VehiclePosition for LidarPoint {
    fn vehicle_position(&self) -> Point3<Vehicle> {
        self.position
    }
}

/// Points in the vehicle frame with random access: what [`fit_ground`] samples from. Slices and
/// vectors of [`VehiclePosition`] items implement it, and so do [`PointColumns`].
pub trait PointSet {
    /// Number of points.
    fn point_count(&self) -> usize;
    /// Coordinates of point `i < point_count()` (m, vehicle frame).
    fn coords_at(&self, i: usize) -> DVec3;
}

impl<P: VehiclePosition> PointSet for [P] {
    fn point_count(&self) -> usize {
        self.len()
    }
    fn coords_at(&self, i: usize) -> DVec3 {
        self[i].vehicle_position().coords
    }
}

impl<P: VehiclePosition> PointSet for Vec<P> {
    fn point_count(&self) -> usize {
        self.as_slice().point_count()
    }
    fn coords_at(&self, i: usize) -> DVec3 {
        self.as_slice().coords_at(i)
    }
}

impl PointSet for PointColumns {
    fn point_count(&self) -> usize {
        self.len()
    }
    fn coords_at(&self, i: usize) -> DVec3 {
        self.position(i).coords
    }
}

/// A ground plane `a·x + b·y + c·z + d = 0` in the vehicle frame, unit normal, `c > 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundPlane {
    /// Normal x.
    pub a: f64,
    /// Normal y.
    pub b: f64,
    /// Normal z (> 0).
    pub c: f64,
    /// Offset: the vehicle origin is `d` above the plane.
    pub d: f64,
    /// Candidates within the inlier threshold of the returned plane (among the points examined:
    /// at most [`GroundConfig::max_examined_points`], an even stride over the input).
    pub inliers: usize,
    /// The fit failed (too few candidates or inliers, normal too tilted, origin too far from
    /// the plane) and this is the flat plane z = 0.
    pub fallback: bool,
}

impl GroundPlane {
    /// The flat plane z = 0, flagged as a fallback.
    pub const fn flat() -> Self {
        Self { a: 0.0, b: 0.0, c: 1.0, d: 0.0, inliers: 0, fallback: true }
    }

    /// The plane `a·x + b·y + c·z + d = 0` (any scale, either orientation), normalised to a
    /// unit normal with `c > 0`. `None` when the coefficients are not finite or the plane is
    /// vertical.
    pub fn from_coefficients(a: f64, b: f64, c: f64, d: f64) -> Option<Self> {
        let n = DVec3::new(a, b, c);
        let len = n.length();
        if !(len.is_finite() && d.is_finite() && len > 0.0) || c == 0.0 {
            return None;
        }
        let s = c.signum() / len;
        Some(Self { a: a * s, b: b * s, c: c * s, d: d * s, inliers: 0, fallback: false })
    }

    /// The unit normal (up).
    pub fn normal(&self) -> DVec3 {
        DVec3::new(self.a, self.b, self.c)
    }

    /// Signed height of `p` above the plane (m).
    pub fn height_above(&self, p: Point3<Vehicle>) -> f64 {
        self.height_above_coords(p.coords)
    }

    /// [`Self::height_above`] on raw vehicle-frame coordinates.
    pub fn height_above_coords(&self, p: DVec3) -> f64 {
        self.a * p.x + self.b * p.y + self.c * p.z + self.d
    }

    /// The z of the plane above (x, y).
    pub fn ground_z(&self, x: f64, y: f64) -> f64 {
        -(self.a * x + self.b * y + self.d) / self.c
    }

    /// The point of the plane above (x, y).
    pub fn ground_point(&self, x: f64, y: f64) -> Point3<Vehicle> {
        Point3::new(x, y, self.ground_z(x, y))
    }

    /// Angle between the normal and the vehicle's +z (rad).
    pub fn tilt_rad(&self) -> f64 {
        self.c.clamp(-1.0, 1.0).acos()
    }

    /// `[a, b, c, d]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.a, self.b, self.c, self.d]
    }
}

/// SplitMix64: a tiny, seedable PRNG (no global state).
#[derive(Clone, Debug)]
pub(crate) struct SplitMix64(u64);

impl SplitMix64 {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`; Lemire's multiply-shift, bias < 2⁻³²·n).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}

/// The plane through three points, up-facing; `None` when they are (nearly) collinear.
fn plane_through(p0: DVec3, p1: DVec3, p2: DVec3) -> Option<(DVec3, f64)> {
    let n = (p1 - p0).cross(p2 - p0);
    let len = n.length();
    if len.is_nan() || len <= 1e-9 {
        return None;
    }
    let n = n / len * if n.z < 0.0 { -1.0 } else { 1.0 };
    Some((n, -n.dot(p0)))
}

/// Least squares `z = α·x + β·y + γ` on `pts` (centred, so well conditioned), as a unit-normal
/// plane. `None` when the points do not span the plane.
fn least_squares(pts: &[DVec3]) -> Option<(DVec3, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mean = pts.iter().fold(DVec3::ZERO, |acc, p| acc + *p) / n;
    let (mut sxx, mut sxy, mut syy, mut sxz, mut syz) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let q = *p - mean;
        sxx += q.x * q.x;
        sxy += q.x * q.y;
        syy += q.y * q.y;
        sxz += q.x * q.z;
        syz += q.y * q.z;
    }
    let det = sxx * syy - sxy * sxy;
    if !(det.is_finite() && det > 1e-9 * (sxx * syy).max(1e-300)) {
        return None;
    }
    let alpha = (sxz * syy - syz * sxy) / det;
    let beta = (syz * sxx - sxz * sxy) / det;
    let gamma = mean.z - alpha * mean.x - beta * mean.y;
    let normal = DVec3::new(-alpha, -beta, 1.0);
    let len = normal.length();
    Some((normal / len, -gamma / len))
}

fn count_inliers(pts: &[DVec3], n: DVec3, d: f64, thr: f64) -> usize {
    pts.iter().filter(|p| (n.dot(**p) + d).abs() <= thr).count()
}

/// How many of `pts` lie within `thr` of the plane `n·p + d = 0`, in f32 over columns (the
/// hypothesis scoring loop, which then vectorises; f32 keeps the distance to a plane within
/// ~10 µm at 100 m, far below any inlier threshold).
fn count_within(pts: &PointColumns, n: DVec3, d: f64, thr: f64) -> usize {
    let (a, b, c, d, thr) = (n.x as f32, n.y as f32, n.z as f32, d as f32, thr as f32);
    let within = pts
        .x
        .iter()
        .zip(&pts.y)
        .zip(&pts.z)
        .map(|((x, y), z)| u32::from((a * x + b * y + c * z + d).abs() <= thr))
        .sum::<u32>();
    within as usize
}

/// Fit the ground plane to `points` (vehicle frame).
///
/// Of at most `max_examined_points` points (an even stride over the input), candidates are the
/// finite points with |z| ≤ `candidate_max_abs_z_m`, horizontal range in
/// [`candidate_min_range_m`, `candidate_max_range_m`], and outside every box of `boxes` grown by
/// `box_margin_m` (pass the frame's labelled boxes). RANSAC scores `iterations` three-point
/// hypotheses on at most `max_candidates` of them (an even stride), rejecting normals tilted
/// more than `max_tilt_deg` and planes more than `max_offset_m` from the origin; the best is
/// refined `refine_rounds` times by least squares on its inliers among all candidates.
///
/// Never fails: when no acceptable plane is found, the result is [`GroundPlane::flat`] with
/// `fallback = true` (and `inliers` counted against z = 0). Validate `cfg` first
/// ([`GroundConfig::validate`]); out-of-range values only make the fallback more likely.
pub fn fit_ground<S: PointSet + ?Sized>(
    points: &S,
    boxes: &[Box3<Vehicle>],
    cfg: &GroundConfig,
) -> GroundPlane {
    let r_lo2 = cfg.candidate_min_range_m.powi(2);
    let r_hi2 = cfg.candidate_max_range_m.powi(2);
    let index = BoxIndex::new(boxes, cfg.box_margin_m, cfg.candidate_max_range_m);
    // A plane needs far fewer points than a frame has: examine an even stride of at most
    // max_examined_points of them (all of them for small inputs).
    let point_stride = points.point_count().div_ceil(cfg.max_examined_points.max(1)).max(1);
    let candidates: Vec<DVec3> = (0..points.point_count())
        .step_by(point_stride)
        .map(|i| points.coords_at(i))
        .filter(|p| {
            let r2 = p.x * p.x + p.y * p.y;
            p.is_finite() && p.z.abs() <= cfg.candidate_max_abs_z_m && r2 >= r_lo2 && r2 <= r_hi2
        })
        .filter(|p| index.is_empty() || !index.contains(*p))
        .collect();
    let thr = cfg.inlier_threshold_m;
    let fallback = |candidates: &[DVec3]| GroundPlane {
        inliers: count_inliers(candidates, DVec3::Z, 0.0, thr),
        ..GroundPlane::flat()
    };
    let min_inliers = cfg.min_inliers.max(3);
    if candidates.len() < min_inliers {
        return fallback(&candidates);
    }
    let stride = candidates.len().div_ceil(cfg.max_candidates.max(3));
    let scored: Vec<DVec3> = candidates.iter().step_by(stride).copied().collect();
    let scored_columns: PointColumns = scored.iter().map(|p| Point3::from_coords(*p)).collect();
    let cos_tilt = cfg.max_tilt_deg.to_radians().cos();
    let acceptable = |n: DVec3, d: f64| n.z >= cos_tilt && d.abs() <= cfg.max_offset_m;
    let mut rng = SplitMix64::new(cfg.seed);
    let mut best: Option<(usize, DVec3, f64)> = None;
    for _ in 0..cfg.iterations {
        let i = rng.below(scored.len());
        let j = rng.below(scored.len());
        let k = rng.below(scored.len());
        if i == j || j == k || i == k {
            continue;
        }
        let Some((n, d)) = plane_through(scored[i], scored[j], scored[k]) else { continue };
        if !acceptable(n, d) {
            continue;
        }
        let count = count_within(&scored_columns, n, d, thr);
        if best.is_none_or(|(c, _, _)| count > c) {
            best = Some((count, n, d));
        }
    }
    let Some((_, mut n, mut d)) = best else { return fallback(&candidates) };
    let mut inliers: Vec<DVec3> = Vec::with_capacity(candidates.len());
    for _ in 0..cfg.refine_rounds {
        inliers.clear();
        inliers.extend(candidates.iter().filter(|p| (n.dot(**p) + d).abs() <= thr));
        match least_squares(&inliers) {
            Some((n2, d2)) if acceptable(n2, d2) => (n, d) = (n2, d2),
            _ => break,
        }
    }
    let count = count_inliers(&candidates, n, d, thr);
    if count < min_inliers {
        return fallback(&candidates);
    }
    GroundPlane { a: n.x, b: n.y, c: n.z, d, inliers: count, fallback: false }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg_points(n: usize, seed: u64, f: impl Fn(f64, f64, f64) -> DVec3) -> Vec<Point3<Vehicle>> {
        let mut rng = SplitMix64::new(seed);
        let mut u = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (0..n).map(|_| Point3::from_coords(f(u(), u(), u()))).collect()
    }

    #[test]
    fn recovers_a_tilted_plane_with_outliers() {
        // z = 0.02·x − 0.01·y − 0.05, with ±1 cm noise; 30% outliers above it.
        let truth = GroundPlane::from_coefficients(0.02, -0.01, -1.0, -0.05).expect("plane");
        let mut pts = lcg_points(6000, 7, |u, v, w| {
            let (x, y) = (u * 70.0 - 35.0, v * 70.0 - 35.0);
            DVec3::new(x, y, 0.02 * x - 0.01 * y - 0.05 + (w - 0.5) * 0.02)
        });
        pts.extend(lcg_points(2600, 8, |u, v, w| {
            DVec3::new(u * 70.0 - 35.0, v * 70.0 - 35.0, 0.1 + w * 0.5)
        }));
        let cfg = GroundConfig { candidate_max_abs_z_m: 2.0, ..GroundConfig::default() };
        let g = fit_ground(&pts, &[], &cfg);
        assert!(!g.fallback);
        for (x, y) in [(0.0, 0.0), (30.0, 20.0), (-30.0, -30.0)] {
            assert!((g.ground_z(x, y) - truth.ground_z(x, y)).abs() < 0.01, "{g:?} at ({x}, {y})");
        }
        assert!((g.normal().length() - 1.0).abs() < 1e-12 && g.c > 0.0);
        assert!(g.inliers >= 5000 && g.inliers <= 6400, "{}", g.inliers);
        // Deterministic.
        assert_eq!(g, fit_ground(&pts, &[], &cfg));
    }

    #[test]
    fn points_in_boxes_are_not_candidates() {
        let ground = lcg_points(2000, 1, |u, v, _| DVec3::new(u * 60.0 - 30.0, v * 60.0 - 30.0, 0.0));
        // A dense slab at z = 0.3 inside a labelled box would win RANSAC if it were used.
        let slab = lcg_points(20_000, 2, |u, v, _| DVec3::new(10.0 + u * 4.0, 5.0 + v * 2.0, 0.3));
        let boxes = [Box3 {
            center: Point3::new(12.0, 6.0, 0.75),
            length: 4.0,
            width: 2.0,
            height: 1.5,
            heading: 0.0,
        }];
        let all: Vec<_> = ground.iter().chain(&slab).copied().collect();
        let g = fit_ground(&all, &boxes, &GroundConfig::default());
        assert!(!g.fallback && g.ground_z(12.0, 6.0).abs() < 1e-9, "{g:?}");
        let outside = |p: &&Point3<Vehicle>| {
            !((9.7..=14.3).contains(&p.x()) && (4.7..=7.3).contains(&p.y()))
                && (3.0..=40.0).contains(&p.x().hypot(p.y()))
        };
        assert_eq!(g.inliers, ground.iter().filter(outside).count());
    }

    #[test]
    fn falls_back_on_empty_input_and_on_a_steep_plane() {
        let g = fit_ground::<[Point3<Vehicle>]>(&[], &[], &GroundConfig::default());
        assert!(g.fallback);
        assert_eq!(g.to_array(), [0.0, 0.0, 1.0, 0.0]);
        // A 30° slope is no road.
        let steep = lcg_points(4000, 3, |u, v, _| {
            let (x, y) = (u * 2.0 + 3.0, v * 40.0 - 20.0);
            DVec3::new(x, y, (x - 4.0) * 0.577)
        });
        let g = fit_ground(&steep, &[], &GroundConfig::default());
        assert!(g.fallback, "{g:?}");
    }

    #[test]
    fn height_above_is_signed_distance() {
        let g = GroundPlane::from_coefficients(0.0, 0.0, -2.0, 1.0).expect("plane"); // z = 0.5
        assert_eq!(g.to_array(), [0.0, 0.0, 1.0, -0.5]);
        assert!((g.height_above(Point3::new(3.0, 4.0, 2.0)) - 1.5).abs() < 1e-12);
        assert!(GroundPlane::from_coefficients(1.0, 0.0, 0.0, 0.0).is_none());
        assert!(GroundPlane::from_coefficients(f64::NAN, 0.0, 1.0, 0.0).is_none());
    }
}
