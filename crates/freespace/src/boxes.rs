//! Point-in-box tests for labelled boxes, grown by a margin, through a coarse BEV index so a
//! frame's ~200k points each test only the few boxes near them.

use ringaug_geometry::{Box3, DVec3, Vehicle};

/// One upright box grown by a margin, with its heading's sine and cosine precomputed.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GrownBox {
    center: DVec3,
    cos: f64,
    sin: f64,
    half: DVec3,
}

impl GrownBox {
    pub(crate) fn new(b: &Box3<Vehicle>, margin: f64) -> Option<Self> {
        if !b.is_valid() {
            return None;
        }
        let (sin, cos) = b.heading.sin_cos();
        let half = DVec3::new(b.length / 2.0 + margin, b.width / 2.0 + margin, b.height / 2.0 + margin);
        Some(Self { center: b.center.coords, cos, sin, half })
    }

    /// Whether `p` is inside (or on) the grown box.
    pub(crate) fn contains(&self, p: DVec3) -> bool {
        let d = p - self.center;
        let x = self.cos * d.x + self.sin * d.y;
        let y = -self.sin * d.x + self.cos * d.y;
        x.abs() <= self.half.x && y.abs() <= self.half.y && d.z.abs() <= self.half.z
    }

    /// Whether the BEV point (x, y) is inside the grown footprint.
    pub(crate) fn contains_xy(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.center.x, y - self.center.y);
        (self.cos * dx + self.sin * dy).abs() <= self.half.x
            && (-self.sin * dx + self.cos * dy).abs() <= self.half.y
    }

    /// Whether the footprint and the axis-aligned square of half side `h` centred on (x, y)
    /// share interior points (separating axes: the square's two and the box's two).
    pub(crate) fn overlaps_square(&self, x: f64, y: f64, h: f64) -> bool {
        let (dx, dy) = (x - self.center.x, y - self.center.y);
        let (c, s) = (self.cos.abs(), self.sin.abs());
        let (u, v) = (self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy);
        dx.abs() < h + c * self.half.x + s * self.half.y
            && dy.abs() < h + s * self.half.x + c * self.half.y
            && u.abs() < self.half.x + h * (c + s)
            && v.abs() < self.half.y + h * (c + s)
    }

    /// Whether height `z` is within the grown box's vertical extent.
    pub(crate) fn contains_z(&self, z: f64) -> bool {
        (z - self.center.z).abs() <= self.half.z
    }

    /// Radius of the footprint's circumscribed circle.
    fn radius_xy(&self) -> f64 {
        self.half.x.hypot(self.half.y)
    }
}

/// Boxes bucketed on a coarse square grid of `bucket_m` cells over ±`half_m`; points outside
/// the grid are tested against every box.
pub(crate) struct BoxIndex {
    boxes: Vec<GrownBox>,
    half_m: f64,
    bucket_m: f64,
    n: usize,
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl BoxIndex {
    pub(crate) fn new(boxes: &[Box3<Vehicle>], margin: f64, half_m: f64) -> Self {
        let boxes: Vec<GrownBox> = boxes.iter().filter_map(|b| GrownBox::new(b, margin)).collect();
        let bucket_m = 2.0;
        let half_m = if half_m.is_finite() { half_m.clamp(1.0, 1000.0) } else { 100.0 };
        let n = ((2.0 * half_m / bucket_m).ceil() as usize).max(1);
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); if boxes.is_empty() { 0 } else { n * n }];
        for (i, b) in boxes.iter().enumerate() {
            let r = b.radius_xy();
            let lo = |v: f64| (((v - r + half_m) / bucket_m).floor().max(0.0) as usize).min(n - 1);
            let hi = |v: f64| (((v + r + half_m) / bucket_m).floor().max(0.0) as usize).min(n - 1);
            if b.center.x + r < -half_m || b.center.x - r > half_m || b.center.y + r < -half_m {
                continue;
            }
            if b.center.y - r > half_m {
                continue;
            }
            for bx in lo(b.center.x)..=hi(b.center.x) {
                for by in lo(b.center.y)..=hi(b.center.y) {
                    lists[bx * n + by].push(i as u32);
                }
            }
        }
        let mut starts = Vec::with_capacity(lists.len() + 1);
        let mut items = Vec::new();
        starts.push(0);
        for l in &lists {
            items.extend_from_slice(l);
            starts.push(items.len() as u32);
        }
        Self { boxes, half_m, bucket_m, n, starts, items }
    }

    /// Whether there are no boxes at all.
    pub(crate) fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// Whether `p` is inside any grown box.
    pub(crate) fn contains(&self, p: DVec3) -> bool {
        if self.boxes.is_empty() {
            return false;
        }
        let (fx, fy) = ((p.x + self.half_m) / self.bucket_m, (p.y + self.half_m) / self.bucket_m);
        let n = self.n as f64;
        if fx >= 0.0 && fy >= 0.0 && fx < n && fy < n {
            let k = fx as usize * self.n + fy as usize;
            let (s, e) = (self.starts[k] as usize, self.starts[k + 1] as usize);
            self.items[s..e].iter().any(|&i| self.boxes[i as usize].contains(p))
        } else {
            self.boxes.iter().any(|b| b.contains(p))
        }
    }
}

impl GrownBox {
    /// Centre (x, y) and circumscribed radius of the footprint.
    pub(crate) fn bev_circle(&self) -> (f64, f64, f64) {
        (self.center.x, self.center.y, self.radius_xy())
    }
}
