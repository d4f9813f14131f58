//! Where objects go: freespace positions, the view and distance rules, ground attachment, the
//! footprint test and the collision test. Pure geometry, no pixels.

use crate::config::{ClassBalance, FootprintCheck, RecomposeConfig, ViewRule};
use crate::store::DbObject;
use rand::RngExt;
use rand_pcg::Pcg64;
use ringaug_core::ObjectClass;
use ringaug_freespace::{CellState, FreespaceMap, GroundPlane};
use ringaug_geometry::{Box3, DVec2, Point3, convex_intersection_area, normalize_angle};

/// Database objects eligible for insertion, sorted by source range, per class.
#[derive(Clone, Debug, Default)]
pub struct Candidates {
    /// (class, object indices sorted by ascending source range, their ranges).
    classes: Vec<(ObjectClass, Vec<usize>, Vec<f64>)>,
    /// All eligible objects, sorted by ascending source range, and their ranges.
    all: (Vec<usize>, Vec<f64>),
}

fn sorted_by_range(objects: &[DbObject], mut ids: Vec<usize>) -> (Vec<usize>, Vec<f64>) {
    ids.sort_by(|a, b| objects[*a].range_m.total_cmp(&objects[*b].range_m).then(a.cmp(b)));
    let ranges = ids.iter().map(|i| objects[*i].range_m).collect();
    (ids, ranges)
}

impl Candidates {
    /// The objects insertion may use (`sparse_only`: those flagged `sparse_keep`).
    pub fn new(objects: &[DbObject], sparse_only: bool) -> Self {
        let eligible: Vec<usize> =
            (0..objects.len()).filter(|i| !sparse_only || objects[*i].record.sparse_keep).collect();
        let mut classes = Vec::new();
        for class in [ObjectClass::Vehicle, ObjectClass::Pedestrian, ObjectClass::Cyclist] {
            let ids: Vec<usize> = eligible.iter().copied().filter(|i| objects[*i].class == class).collect();
            if !ids.is_empty() {
                let (ids, ranges) = sorted_by_range(objects, ids);
                classes.push((class, ids, ranges));
            }
        }
        Self { classes, all: sorted_by_range(objects, eligible) }
    }

    /// How many objects are eligible.
    pub fn len(&self) -> usize {
        self.all.0.len()
    }

    /// Whether none is.
    pub fn is_empty(&self) -> bool {
        self.all.0.is_empty()
    }

    /// Draw an object for a target at BEV position `(x, y)`, or `None` when no object satisfies
    /// the rules.
    pub fn choose(
        &self,
        objects: &[DbObject],
        target: DVec2,
        cfg: &RecomposeConfig,
        rng: &mut Pcg64,
    ) -> Option<usize> {
        // Distance rule r_t > r_s (1 − d_r): the candidates are a prefix of the range order.
        let limit = target.length() / (1.0 - cfg.d_r);
        let side_ok =
            |i: usize| cfg.view_rule == ViewRule::Consistent || objects[i].box3.center.y() * target.y > 0.0;
        let pick = |ids: &[usize], ranges: &[f64], rng: &mut Pcg64| -> Option<usize> {
            let n = ranges.partition_point(|r| *r < limit);
            match cfg.view_rule {
                ViewRule::Consistent => (n > 0).then(|| ids[rng.random_range(0..n)]),
                ViewRule::Paper => {
                    let ok: Vec<usize> = ids[..n].iter().copied().filter(|i| side_ok(*i)).collect();
                    (!ok.is_empty()).then(|| ok[rng.random_range(0..ok.len())])
                }
            }
        };
        match cfg.class_balance {
            ClassBalance::Objects => pick(&self.all.0, &self.all.1, rng),
            ClassBalance::Classes => {
                let usable: Vec<&(ObjectClass, Vec<usize>, Vec<f64>)> = self
                    .classes
                    .iter()
                    .filter(|(_, ids, ranges)| {
                        let n = ranges.partition_point(|r| *r < limit);
                        ids[..n].iter().any(|i| side_ok(*i))
                    })
                    .collect();
                if usable.is_empty() {
                    return None;
                }
                let (_, ids, ranges) = usable[rng.random_range(0..usable.len())];
                pick(ids, ranges, rng)
            }
        }
    }
}

/// The freespace cells placement samples: valid (free and camera-visible) cells whose centre
/// lies within [min_range_m, max_range_m] of the vehicle origin, row-major.
pub fn sampling_cells(map: &FreespaceMap, cfg: &RecomposeConfig) -> Vec<(usize, usize)> {
    map.valid_cells()
        .filter(|&(r, c)| {
            let (x, y) = map.cell_center(r, c);
            let d = x.hypot(y);
            d >= cfg.min_range_m && d <= cfg.max_range_m
        })
        .collect()
}

/// A uniformly jittered position inside a uniformly drawn cell.
pub fn draw_position(map: &FreespaceMap, cells: &[(usize, usize)], rng: &mut Pcg64) -> DVec2 {
    let (r, c) = cells[rng.random_range(0..cells.len())];
    let (x, y) = map.cell_center(r, c);
    let h = map.cell_m() / 2.0;
    DVec2::new(x + rng.random_range(-h..h), y + rng.random_range(-h..h))
}

/// The box of `object` moved to `target`: by the view rule, with its bottom on `ground`.
pub fn placed_box(object: &DbObject, target: DVec2, ground: &GroundPlane, rule: ViewRule) -> Box3 {
    let b = &object.box3;
    let heading = match rule {
        ViewRule::Consistent => normalize_angle(b.heading + (target.y.atan2(target.x) - object.bearing)),
        ViewRule::Paper => b.heading,
    };
    let z = ground.ground_z(target.x, target.y) + b.height / 2.0;
    Box3 { center: Point3::new(target.x, target.y, z), heading, ..*b }
}

fn cell_square(map: &FreespaceMap, r: usize, c: usize) -> [DVec2; 4] {
    let (x, y) = map.cell_center(r, c);
    let h = map.cell_m() / 2.0;
    [DVec2::new(x + h, y - h), DVec2::new(x + h, y + h), DVec2::new(x - h, y + h), DVec2::new(x - h, y - h)]
}

/// The cells of `map` that the footprint polygon overlaps (with positive area), row-major.
pub fn footprint_cells(map: &FreespaceMap, b: &Box3) -> Vec<(usize, usize)> {
    let corners = b.bev_corners();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in &corners {
        (x0, y0, x1, y1) = (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y));
    }
    let n = map.cells() as i64;
    let half = map.cells() as f64 * map.cell_m() / 2.0;
    // Row r holds x in (half − (r+1)·cell, half − r·cell]; column c likewise for y.
    let idx = |v: f64| ((half - v) / map.cell_m()).floor() as i64;
    let (r0, r1) = (idx(x1).max(0), idx(x0).min(n - 1));
    let (c0, c1) = (idx(y1).max(0), idx(y0).min(n - 1));
    // The footprint's edges with inward unit normals (its corners run either way round).
    let turn = (corners[1] - corners[0]).perp_dot(corners[2] - corners[1]).signum();
    let edges: [(DVec2, DVec2); 4] = std::array::from_fn(|k| {
        let (a, b) = (corners[k], corners[(k + 1) % 4]);
        (a, (b - a).perp().normalize_or_zero() * turn)
    });
    let mut out = Vec::new();
    for r in r0..=r1 {
        for c in c0..=c1 {
            let sq = cell_square(map, r as usize, c as usize);
            // Two cases decide without clipping, with the clipped area's answer: a cell wholly
            // outside one edge shares no area; a cell whose centre lies inside by more than
            // INSIDE_M shares at least (2·INSIDE_M)² > 1e-9 m². Only cells on an edge are clipped.
            if edges.iter().any(|(a, n)| sq.iter().all(|q| (*q - *a).dot(*n) <= 0.0)) {
                continue;
            }
            let centre = (sq[0] + sq[2]) / 2.0;
            if edges.iter().all(|(a, n)| (centre - *a).dot(*n) >= INSIDE_M)
                || convex_intersection_area(&sq, &corners) > 1e-9
            {
                out.push((r as usize, c as usize));
            }
        }
    }
    out
}

/// A cell centre this far inside every edge of a footprint overlaps it (m).
const INSIDE_M: f64 = 1e-4;

/// Whether the box stands on valid freespace, by the configured test. A footprint leaving the
/// grid fails.
pub fn on_freespace(map: &FreespaceMap, b: &Box3, check: FootprintCheck) -> bool {
    let valid = |x: f64, y: f64| map.state_at(x, y) == CellState::Valid;
    let c = b.center.coords;
    match check {
        FootprintCheck::Centre => valid(c.x, c.y),
        FootprintCheck::Corners => valid(c.x, c.y) && b.bev_corners().iter().all(|p| valid(p.x, p.y)),
        FootprintCheck::All => {
            let half = map.cells() as f64 * map.cell_m() / 2.0;
            let inside = b.bev_corners().iter().all(|p| p.x.abs() < half && p.y.abs() < half);
            inside && footprint_cells(map, b).iter().all(|&(r, c)| map.state(r, c) == CellState::Valid)
        }
    }
}

/// Whether two boxes' BEV footprints, each grown by `margin_m` on every side, overlap.
pub fn collides(a: &Box3, b: &Box3, margin_m: f64) -> bool {
    let grow = |x: &Box3| Box3 { length: x.length + 2.0 * margin_m, width: x.width + 2.0 * margin_m, ..*x };
    let (a, b) = (grow(a), grow(b));
    let reach = (a.length.hypot(a.width) + b.length.hypot(b.width)) / 2.0;
    (a.center.coords.truncate() - b.center.coords.truncate()).length() < reach
        && a.bev_intersection(&b) > 1e-9
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn footprint_cells_are_the_cells_of_positive_clipped_area() {
        let map = FreespaceMap::from_states(64, 0.4, vec![0; 64 * 64]).unwrap();
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for k in 0..500 {
            // Boxes of every size and heading, some on cell edges and corners exactly.
            let snap = |v: f64| if k % 5 == 0 { (v / 0.4).round() * 0.4 } else { v };
            let b = Box3 {
                center: Point3::new(snap(next() * 16.0 - 8.0), snap(next() * 16.0 - 8.0), 0.0),
                length: if k % 7 == 0 { 0.8 } else { 0.05 + next() * 6.0 },
                width: if k % 7 == 0 { 0.4 } else { 0.05 + next() * 3.0 },
                height: 1.5,
                heading: if k % 3 == 0 { 0.0 } else { next() * 6.3 - 3.15 },
            };
            let exact: Vec<(usize, usize)> = (0..64)
                .flat_map(|r| (0..64).map(move |c| (r, c)))
                .filter(|&(r, c)| convex_intersection_area(&cell_square(&map, r, c), &b.bev_corners()) > 1e-9)
                .collect();
            assert_eq!(footprint_cells(&map, &b), exact, "box {k}: {b:?}");
        }
    }
}
