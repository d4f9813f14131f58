//! The grid, the raw classification, the polar completion and the final map.

use crate::boxes::GrownBox;
use crate::config::{FootprintMode, FreespaceConfig};
use crate::error::FreespaceError;
use crate::ground::GroundPlane;
use ringaug_core::PointColumns;
use ringaug_geometry::DVec3;
use ringaug_geometry::{Box3, Vehicle, WaymoCameraModel};
use std::f64::consts::PI;

/// The square BEV grid: `cells × cells` cells of `cell_m`, centred on the vehicle origin.
/// Row 0 is the front (x = +half), column 0 the left (y = +half), as in the synthetic truth:
/// the centre of cell (r, c) is x = half − (r + ½)·cell_m, y = half − (c + ½)·cell_m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Cells per side.
    pub cells: usize,
    /// Cell side (m).
    pub cell_m: f64,
}

impl Grid {
    /// Half the side of the grid (m).
    pub fn half_extent_m(&self) -> f64 {
        self.cells as f64 * self.cell_m / 2.0
    }

    /// The cell holding (x, y) (vehicle frame, m); `None` outside the grid or for NaN.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let half = self.half_extent_m();
        let (fr, fc) = ((half - x) / self.cell_m, (half - y) / self.cell_m);
        let n = self.cells as f64;
        (fr >= 0.0 && fc >= 0.0 && fr < n && fc < n).then_some((fr as usize, fc as usize))
    }

    /// The centre (x, y) of cell (r, c) (vehicle frame, m).
    pub fn cell_center(&self, r: usize, c: usize) -> (f64, f64) {
        let half = self.half_extent_m();
        (half - (r as f64 + 0.5) * self.cell_m, half - (c as f64 + 0.5) * self.cell_m)
    }
}

/// What the LiDAR says about a cell before completion (values as stored in [`RawGrid`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum RawState {
    /// 0: no usable return.
    Unknown = 0,
    /// 1: ground returns and no obstacle return.
    Ground = 1,
    /// 2: the footprint of a labelled movable object, counted as ground
    /// ([`FootprintMode::Ground`]). Free itself, but it is no observation of what lies behind
    /// it: completion carries the state from before the object, and the fill gap keeps counting.
    Footprint = 2,
    /// 3: obstacle returns. The values are ordered by precedence: where a polar bin gathers
    /// several cells, the highest wins.
    Obstacle = 3,
    /// 4: the footprint of a labelled movable object counted as occupied
    /// ([`FootprintMode::Occupied`], the raw-scene map): not free, like an obstacle, but not
    /// grown by `obstacle_dilation_cells` (the box is exact, and the collision filter keeps new
    /// boxes off it; the growth is for returns, whose cell says little about where within it the
    /// surface is).
    Occupied = 4,
}

impl RawState {
    /// From the stored value.
    pub fn from_u8(v: u8) -> Option<Self> {
        match v {
            0 => Some(Self::Unknown),
            1 => Some(Self::Ground),
            2 => Some(Self::Footprint),
            3 => Some(Self::Obstacle),
            4 => Some(Self::Occupied),
            _ => None,
        }
    }

    /// Free ground (observed, or a footprint counted as ground).
    pub fn is_free(self) -> bool {
        matches!(self, Self::Ground | Self::Footprint)
    }
}

/// The state of a cell of the final map (values as stored and as written to PNG).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CellState {
    /// 0: seen by a camera, not free (an obstacle, or completed as invalid).
    Invalid = 0,
    /// 1: seen by a camera and free ground: objects may be placed here.
    Valid = 1,
    /// 2: seen by no camera, not free.
    HiddenInvalid = 2,
    /// 3: seen by no camera, free ground (never sampled for placement; kept so the 360° map
    /// is not lost).
    HiddenFree = 3,
}

impl CellState {
    /// From the stored value.
    pub fn from_u8(v: u8) -> Option<Self> {
        match v {
            0 => Some(Self::Invalid),
            1 => Some(Self::Valid),
            2 => Some(Self::HiddenInvalid),
            3 => Some(Self::HiddenFree),
            _ => None,
        }
    }

    /// Free ground, whether a camera sees it or not.
    pub fn is_ground_free(self) -> bool {
        matches!(self, Self::Valid | Self::HiddenFree)
    }

    /// Seen by some camera.
    pub fn is_visible(self) -> bool {
        matches!(self, Self::Valid | Self::Invalid)
    }

    fn of(free: bool, visible: bool) -> Self {
        match (free, visible) {
            (true, true) => Self::Valid,
            (false, true) => Self::Invalid,
            (true, false) => Self::HiddenFree,
            (false, false) => Self::HiddenInvalid,
        }
    }
}

/// The sparse classification: one [`RawState`] per cell, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct RawGrid {
    grid: Grid,
    states: Vec<u8>,
}

impl RawGrid {
    /// A grid from row-major [`RawState`] values (for tests and imports).
    pub fn from_states(cells: usize, cell_m: f64, states: Vec<u8>) -> Result<Self, FreespaceError> {
        if states.len() != cells * cells {
            return Err(FreespaceError::SizeMismatch { expected: cells, got: states.len() });
        }
        if let Some(i) = states.iter().position(|v| RawState::from_u8(*v).is_none()) {
            return Err(FreespaceError::InvalidValue {
                what: "raw",
                value: states[i],
                row: i / cells,
                col: i % cells,
            });
        }
        Ok(Self { grid: Grid { cells, cell_m }, states })
    }

    /// The grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// The state of cell (r, c); `Unknown` outside the grid.
    pub fn state(&self, r: usize, c: usize) -> RawState {
        if r >= self.grid.cells || c >= self.grid.cells {
            return RawState::Unknown;
        }
        RawState::from_u8(self.states[r * self.grid.cells + c]).unwrap_or(RawState::Unknown)
    }

    /// Row-major [`RawState`] values.
    pub fn states(&self) -> &[u8] {
        &self.states
    }

    /// How many cells are in state `s`.
    pub fn count(&self, s: RawState) -> usize {
        self.states.iter().filter(|v| **v == s as u8).count()
    }
}

/// Which cells some camera sees: a cell is visible when the point of the ground plane above its
/// centre projects, through the camera's distortion model, inside that camera's image.
#[derive(Clone, Debug, PartialEq)]
pub struct VisibilityMask {
    cells: usize,
    visible: Vec<bool>,
}

impl VisibilityMask {
    /// The mask of a rig over `grid`, against `ground` (the rig is fixed on the vehicle, so one
    /// mask serves a whole segment; the plane's frame-to-frame wobble moves it by far less than a
    /// cell). About 0.3 M projections for 256² cells and five cameras: compute it once.
    pub fn compute(grid: Grid, cameras: &[WaymoCameraModel], ground: &GroundPlane) -> Self {
        let n = grid.cells;
        let mut visible = vec![false; n * n];
        let mut last = 0usize;
        for r in 0..n {
            for c in 0..n {
                let (x, y) = grid.cell_center(r, c);
                let p = ground.ground_point(x, y);
                // The camera that saw the previous cell is the likeliest to see this one.
                let seen = (0..cameras.len())
                    .map(|k| (k + last) % cameras.len())
                    .find(|&k| cameras[k].project(p).is_some_and(|px| cameras[k].contains(px)));
                if let Some(k) = seen {
                    visible[r * n + c] = true;
                    last = k;
                }
            }
        }
        Self { cells: n, visible }
    }

    /// Every cell visible (for tests, or for a 360° map without camera restriction).
    pub fn all_visible(cells: usize) -> Self {
        Self { cells, visible: vec![true; cells * cells] }
    }

    /// Cells per side.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// Whether cell (r, c) is visible (`false` outside the grid).
    pub fn is_visible(&self, r: usize, c: usize) -> bool {
        r < self.cells && c < self.cells && self.visible[r * self.cells + c]
    }

    /// Fraction of visible cells.
    pub fn fraction(&self) -> f64 {
        self.visible.iter().filter(|v| **v).count() as f64 / self.visible.len().max(1) as f64
    }
}

const NONE: u32 = u32::MAX;

/// A [`FreespaceBuilder`] kept while the rig stays the same: the visibility mask and the polar
/// tables depend only on the cameras, so a segment builds them once. The mask is computed on
/// the flat ground z = 0 of the vehicle frame (Waymo's vehicle origin sits at road level), never
/// on some frame's fitted plane: frames processed in parallel would otherwise make the maps
/// depend on which frame reached the cache first.
#[derive(Debug, Default)]
pub struct BuilderCache {
    current: Option<(Vec<WaymoCameraModel>, std::sync::Arc<FreespaceBuilder>)>,
}

impl BuilderCache {
    /// The builder for `cameras`, made only when the rig differs from the last one.
    pub fn get(
        &mut self,
        cfg: &FreespaceConfig,
        cameras: &[WaymoCameraModel],
    ) -> Result<std::sync::Arc<FreespaceBuilder>, FreespaceError> {
        if let Some((rig, b)) = &self.current
            && rig.as_slice() == cameras
        {
            return Ok(b.clone());
        }
        let b = std::sync::Arc::new(FreespaceBuilder::for_rig(cfg, cameras, &GroundPlane::flat())?);
        self.current = Some((cameras.to_vec(), b.clone()));
        Ok(b)
    }
}

/// Builds freespace maps for one configuration and rig. Construction precomputes the polar
/// look-up tables (which cell each polar bin samples, which bin each cell reads back) and holds
/// the visibility mask, so [`FreespaceBuilder::build`] per frame is a few passes over flat
/// arrays on one thread.
#[derive(Clone, Debug)]
pub struct FreespaceBuilder {
    cfg: FreespaceConfig,
    grid: Grid,
    visibility: VisibilityMask,
    radial_bins: usize,
    /// Per polar bin (ray-major: `a · radial_bins + k`), the cell its centre falls in.
    bin_cell: Vec<u32>,
    /// Per cell, the polar bin its centre falls in.
    cell_bin: Vec<u32>,
}

impl FreespaceBuilder {
    /// A builder for `cfg` (validated here) with a given visibility mask.
    pub fn new(cfg: &FreespaceConfig, visibility: VisibilityMask) -> Result<Self, FreespaceError> {
        cfg.validate()?;
        let grid = Grid { cells: cfg.cells, cell_m: cfg.cell_m };
        if visibility.cells != grid.cells {
            return Err(FreespaceError::SizeMismatch { expected: grid.cells, got: visibility.cells });
        }
        let a_bins = cfg.angle_bins;
        let step = cfg.radial_step_m;
        let radial_bins = (grid.half_extent_m() * std::f64::consts::SQRT_2 / step).ceil() as usize + 1;
        let mut bin_cell = vec![NONE; a_bins * radial_bins];
        for a in 0..a_bins {
            let theta = (a as f64 + 0.5) * 2.0 * PI / a_bins as f64 - PI;
            let (s, c) = theta.sin_cos();
            for k in 0..radial_bins {
                let rho = (k as f64 + 0.5) * step;
                if let Some((r, col)) = grid.cell_of(rho * c, rho * s) {
                    bin_cell[a * radial_bins + k] = (r * grid.cells + col) as u32;
                }
            }
        }
        let n = grid.cells;
        let mut cell_bin = vec![0u32; n * n];
        for r in 0..n {
            for c in 0..n {
                let (x, y) = grid.cell_center(r, c);
                let a = (((y.atan2(x) + PI) / (2.0 * PI) * a_bins as f64) as usize).min(a_bins - 1);
                let k = ((x.hypot(y) / step) as usize).min(radial_bins - 1);
                cell_bin[r * n + c] = (a * radial_bins + k) as u32;
            }
        }
        Ok(Self { cfg: cfg.clone(), grid, visibility, radial_bins, bin_cell, cell_bin })
    }

    /// A builder whose visibility mask comes from `cameras` over `ground`
    /// ([`VisibilityMask::compute`]).
    pub fn for_rig(
        cfg: &FreespaceConfig,
        cameras: &[WaymoCameraModel],
        ground: &GroundPlane,
    ) -> Result<Self, FreespaceError> {
        cfg.validate()?;
        let grid = Grid { cells: cfg.cells, cell_m: cfg.cell_m };
        Self::new(cfg, VisibilityMask::compute(grid, cameras, ground))
    }

    /// The grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// The configuration.
    pub fn config(&self) -> &FreespaceConfig {
        &self.cfg
    }

    /// The visibility mask.
    pub fn visibility(&self) -> &VisibilityMask {
        &self.visibility
    }

    /// Classify cells from the LiDAR: heights above `ground` between ±`ground_tolerance_m`
    /// are ground returns, between `obstacle_min_height_m` and `obstacle_max_height_m`
    /// obstacle returns, anything else is ignored. Points inside `movable` boxes grown by
    /// `box_margin_m` are ignored; the footprints (cell centre inside the box) are ground or
    /// obstacle as `footprints` says. An obstacle return beats ground and footprint.
    pub fn classify(
        &self,
        points: &PointColumns,
        ground: &GroundPlane,
        movable: &[Box3<Vehicle>],
    ) -> RawGrid {
        let cfg = &self.cfg;
        let n = self.grid.cells;
        let nn = n * n;
        // Per cell: returns counted as [ground, obstacle, overhang, ignored]; one extra cell at
        // the end gathers the points outside the grid, so the loop below has no early exits.
        let mut counts = vec![[0u8; 4]; nn + 1];
        let mut counts_odd = vec![[0u8; 4]; nn + 1];
        // Per cell, the grown boxes that may reach it: only points there take the box test.
        let cell_boxes = self.cell_boxes(movable, cfg.box_margin_m);
        let near_box: Vec<bool> = (0..=nn).map(|i| cell_boxes.any(i)).collect();
        // In chunks: a branch-free (vectorisable) pass to (cell, class) in f32, then the
        // counting pass.
        const CHUNK: usize = 512;
        let (mut cells, mut classes, mut waiting) = ([0u32; CHUNK], [0u8; CHUNK], [0u16; CHUNK]);
        let F32Setup { half, inv_cell, nf, plane: [a, b, c, d], tol, o_lo, o_hi, h_hi } =
            F32Setup::new(self.grid, cfg, ground);
        let count = points.len();
        for start in (0..count).step_by(CHUNK) {
            let end = (start + CHUNK).min(count);
            let (xs, ys, zs) = (&points.x[start..end], &points.y[start..end], &points.z[start..end]);
            let outputs = cells.iter_mut().zip(classes.iter_mut());
            for (((x, y), z), (cell, class)) in xs.iter().zip(ys).zip(zs).zip(outputs) {
                let (fr, fc) = ((half - x) * inv_cell, (half - y) * inv_cell);
                let in_grid = (fr >= 0.0) & (fc >= 0.0) & (fr < nf) & (fc < nf);
                let index = floor_index(fr).wrapping_mul(n as u32).wrapping_add(floor_index(fc));
                *cell = if in_grid { index } else { nn as u32 };
                let h = a * x + b * y + c * z + d;
                // Ground first, then obstacle, then overhang; 3 = ignored.
                let is_ground = h.abs() <= tol;
                let is_obstacle = !is_ground & (h >= o_lo) & (h <= o_hi);
                let is_high = !is_ground & !is_obstacle & (h > o_hi) & (h <= h_hi);
                *class = 3 - 3 * u8::from(is_ground) - 2 * u8::from(is_obstacle) - u8::from(is_high);
            }
            // Obstacle and overhang returns in cells a box may reach wait for the exact box test
            // (ground returns skip it: inside a footprint the footprint rule decides the cell
            // anyway, and in the margin around it the ground is real ground). Branch-free: a
            // deferred return is counted as ignored for now.
            let mut deferred = 0;
            // Two count arrays, alternating, so that runs of returns in one cell (consecutive
            // in a scan) do not chain every increment on the previous one.
            let mut count = |k: usize, counts: &mut [[u8; 4]]| {
                let (cell, class) = (cells[k] as usize, classes[k]);
                let defer = near_box[cell] & ((class == 1) | (class == 2));
                waiting[deferred] = k as u16;
                deferred += usize::from(defer);
                let slot = if defer { 3 } else { usize::from(class) };
                let v = &mut counts[cell][slot];
                *v = v.saturating_add(1);
            };
            let len = end - start;
            for k in (0..len & !1).step_by(2) {
                count(k, &mut counts);
                count(k + 1, &mut counts_odd);
            }
            if len % 2 == 1 {
                count(len - 1, &mut counts);
            }
            for &k in &waiting[..deferred] {
                let k = usize::from(k);
                if !cell_boxes.contains(cells[k] as usize, points.position(start + k).coords) {
                    let v = &mut counts[cells[k] as usize][usize::from(classes[k])];
                    *v = v.saturating_add(1);
                }
            }
        }
        for (c, o) in counts.iter_mut().zip(&counts_odd) {
            for (a, b) in c.iter_mut().zip(o) {
                *a = a.saturating_add(*b);
            }
        }
        // Footprint cells: those whose centre the box holds (as ground), or every cell the box
        // overlaps (as occupied: no part of an occupied cell is free).
        let mut footprint = vec![false; n * n];
        let occupied = cfg.footprints == FootprintMode::Occupied;
        for b in movable.iter().filter_map(|b| GrownBox::new(b, 0.0)) {
            if occupied {
                self.for_cells_overlapping(&b, |r, c| footprint[r * n + c] = true);
            } else {
                self.rasterize(&b, &mut footprint);
            }
        }
        let footprint_state = match cfg.footprints {
            FootprintMode::Ground => RawState::Footprint,
            FootprintMode::Occupied => RawState::Occupied,
        };
        let (min_g, min_o) = (cfg.min_ground_points, cfg.min_obstacle_points);
        let states = (0..n * n)
            .map(|i| {
                let [ground_count, obstacle_count, high_count, _] = counts[i];
                let grounded = u32::from(ground_count) >= min_g;
                let s = if u32::from(obstacle_count) >= min_o
                    || (!grounded && !footprint[i] && u32::from(high_count) >= min_o)
                {
                    RawState::Obstacle
                } else if footprint[i] {
                    footprint_state
                } else if grounded {
                    RawState::Ground
                } else {
                    RawState::Unknown
                };
                s as u8
            })
            .collect();
        RawGrid { grid: self.grid, states }
    }

    /// The returns of one frame that its neighbours' maps may borrow ([`crate::history`]): those
    /// in the grid, in the ground, obstacle or overhang band of this frame's `ground`, and
    /// outside every `movable` box grown by `box_margin_m` (what moves is no evidence for another
    /// moment). Where LiDAR is dense a cell keeps at most twice the returns a state needs per
    /// band, in scan order: more change no decision and only cost time.
    pub fn static_returns(
        &self,
        points: &PointColumns,
        ground: &GroundPlane,
        movable: &[Box3<Vehicle>],
    ) -> PointColumns {
        self.thin_returns(points, ground, movable, true)
    }

    /// The returns of a frame that decide its own classification, thinned as in
    /// [`Self::static_returns`] but with ground returns inside movable boxes kept (as
    /// [`Self::classify`] counts them): classifying these gives the same raw grid as classifying
    /// all of them, from a few percent of the points.
    pub fn own_returns(
        &self,
        points: &PointColumns,
        ground: &GroundPlane,
        movable: &[Box3<Vehicle>],
    ) -> PointColumns {
        self.thin_returns(points, ground, movable, false)
    }

    fn thin_returns(
        &self,
        points: &PointColumns,
        ground: &GroundPlane,
        movable: &[Box3<Vehicle>],
        lent: bool,
    ) -> PointColumns {
        let cfg = &self.cfg;
        let n = self.grid.cells;
        let cell_boxes = self.cell_boxes(movable, cfg.box_margin_m);
        let cap = (2 * cfg.min_ground_points.max(cfg.min_obstacle_points)).min(255) as u8;
        let mut kept = vec![[0u8; 3]; n * n];
        let F32Setup { half, inv_cell, nf, plane: [a, b, c, d], tol, o_lo, o_hi, h_hi } =
            F32Setup::new(self.grid, cfg, ground);
        let mut out = PointColumns::default();
        for (i, ((&x, &y), &z)) in points.x.iter().zip(&points.y).zip(&points.z).enumerate() {
            let (fr, fc) = ((half - x) * inv_cell, (half - y) * inv_cell);
            if !(fr >= 0.0 && fc >= 0.0 && fr < nf && fc < nf) {
                continue;
            }
            let cell = (floor_index(fr) * n as u32 + floor_index(fc)) as usize;
            let h = a * x + b * y + c * z + d;
            let band = if h.abs() <= tol {
                0
            } else if (o_lo..=o_hi).contains(&h) {
                1
            } else if h > o_hi && h <= h_hi {
                2
            } else {
                continue;
            };
            let k = &mut kept[cell][band];
            let box_test = lent || band > 0;
            if *k >= cap
                || (box_test && cell_boxes.any(cell) && cell_boxes.contains(cell, points.position(i).coords))
            {
                continue;
            }
            *k += 1;
            out.x.push(x);
            out.y.push(y);
            out.z.push(z);
        }
        out
    }

    /// Per cell, the boxes of `movable` grown by `margin` whose footprint may reach it (its
    /// centre within `margin` + one cell of the box), flagged when the whole cell lies inside
    /// the grown footprint (then only the height decides).
    fn cell_boxes(&self, movable: &[Box3<Vehicle>], margin: f64) -> CellBoxes {
        let nn = self.grid.cells * self.grid.cells;
        let grown: Vec<GrownBox> = movable.iter().filter_map(|b| GrownBox::new(b, margin)).collect();
        // (cell, box, whole cell inside), sorted by cell: a counting sort into CSR.
        let mut found: Vec<(u32, u32, bool)> = Vec::new();
        let h = self.grid.cell_m / 2.0;
        for (k, b) in movable.iter().filter_map(|b| GrownBox::new(b, margin + self.grid.cell_m)).enumerate() {
            self.for_cells_in(&b, |r, c| {
                let (x, y) = self.grid.cell_center(r, c);
                let full = [(-h, -h), (-h, h), (h, -h), (h, h)]
                    .iter()
                    .all(|(dx, dy)| grown[k].contains_xy(x + dx, y + dy));
                found.push(((r * self.grid.cells + c) as u32, k as u32, full));
            });
        }
        // One extra cell (for points outside the grid) without boxes.
        let mut start = vec![0u32; nn + 2];
        for (cell, _, _) in &found {
            start[*cell as usize + 1] += 1;
        }
        for i in 0..=nn {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut entries = vec![(0u32, false); found.len()];
        for (cell, k, full) in found {
            entries[fill[cell as usize] as usize] = (k, full);
            fill[cell as usize] += 1;
        }
        CellBoxes { boxes: grown, start, entries }
    }

    /// Mark the cells whose centre is inside the footprint of `b`.
    fn rasterize(&self, b: &GrownBox, out: &mut [bool]) {
        let n = self.grid.cells;
        self.for_cells_in(b, |r, c| out[r * n + c] = true);
    }

    /// Call `f(r, c)` for the cells that share interior points with the footprint of `b`.
    fn for_cells_overlapping(&self, b: &GrownBox, f: impl FnMut(usize, usize)) {
        let h = self.grid.cell_m / 2.0;
        self.for_cells_near(b, self.grid.cell_m, |x, y| b.overlaps_square(x, y, h), f);
    }

    /// Call `f(r, c)` for the cells whose centre is inside the footprint of `b`.
    fn for_cells_in(&self, b: &GrownBox, f: impl FnMut(usize, usize)) {
        self.for_cells_near(b, 0.0, |x, y| b.contains_xy(x, y), f);
    }

    /// Call `f(r, c)` for the cells within `pad_m` of the footprint's circumscribed circle whose
    /// centre passes `keep`.
    fn for_cells_near(
        &self,
        b: &GrownBox,
        pad_m: f64,
        keep: impl Fn(f64, f64) -> bool,
        mut f: impl FnMut(usize, usize),
    ) {
        let g = self.grid;
        let n = g.cells;
        let half = g.half_extent_m();
        let (cx, cy, rad) = b.bev_circle();
        let rad = rad + pad_m;
        let to_index = |v: f64| ((half - v) / g.cell_m).floor();
        let (r0, r1) = (to_index(cx + rad).max(0.0), to_index(cx - rad).min(n as f64 - 1.0));
        let (c0, c1) = (to_index(cy + rad).max(0.0), to_index(cy - rad).min(n as f64 - 1.0));
        if !(r0 <= r1 && c0 <= c1) {
            return;
        }
        for r in r0 as usize..=r1 as usize {
            for c in c0 as usize..=c1 as usize {
                let (x, y) = g.cell_center(r, c);
                if keep(x, y) {
                    f(r, c);
                }
            }
        }
    }

    /// Complete `raw` in polar coordinates and apply the visibility mask.
    ///
    /// 1. Observed obstacles grow by `obstacle_dilation_cells` (Chebyshev).
    /// 2. Cartesian → polar: each bin (angle a, radius k) takes the state of the cell its centre
    ///    falls in; every known cell is also written into the bin of its own centre (obstacle
    ///    beats ground beats unknown), so no observation is lost where bins are wider than cells.
    /// 3. Along each ray outward, an unknown bin takes the state of the previous bin; the state
    ///    before the first bin is invalid (the paper's V(0, j)). Two guards for precision: a
    ///    movable footprint is free but is no observation (the object hid what lies behind it),
    ///    so the ray carries the state from before it, at most `max_fill_gap_m` into the
    ///    object's shadow; and free ground is carried at most `max_fill_gap_m`, and at most
    ///    `max_fill_gap_ratio` × its range, past the last observation.
    /// 4. Polar → Cartesian: a known cell keeps its state; an unknown cell takes the bin of its
    ///    centre, so every cell gets a state (no gaps).
    /// 5. A cell is `Valid` when it is ground and visible.
    pub fn complete(&self, raw: &RawGrid) -> Result<FreespaceMap, FreespaceError> {
        let n = self.grid.cells;
        if raw.grid.cells != n {
            return Err(FreespaceError::SizeMismatch { expected: n, got: raw.grid.cells });
        }
        let work = dilate_obstacles(&raw.states, n, self.cfg.obstacle_dilation_cells as usize);
        let unknown = RawState::Unknown as u8;
        let mut polar: Vec<u8> =
            self.bin_cell.iter().map(|&i| if i == NONE { unknown } else { work[i as usize] }).collect();
        for (cell, &bin) in self.cell_bin.iter().enumerate() {
            let v = &mut polar[bin as usize];
            *v = (*v).max(work[cell]);
        }
        let (ground, footprint, obstacle) =
            (RawState::Ground as u8, RawState::Footprint as u8, RawState::Obstacle as u8);
        let max_gap = (self.cfg.max_fill_gap_m / self.cfg.radial_step_m).floor() as usize;
        let ratio = self.cfg.max_fill_gap_ratio;
        // Bins free ground may be carried past an observation at radius bin k.
        let carry: Vec<usize> =
            (0..self.radial_bins).map(|k| max_gap.min(((k as f64 + 0.5) * ratio).floor() as usize)).collect();
        let max_shadow = (self.cfg.max_shadow_fill_m / self.cfg.radial_step_m).floor() as usize;
        for ray in polar.chunks_exact_mut(self.radial_bins) {
            // The carried state, bins since the last observation, and the most bins allowed.
            let (mut prev, mut gap, mut allowed) = (obstacle, 0usize, 0usize);
            for (k, v) in ray.iter_mut().enumerate() {
                if *v == unknown {
                    gap += 1;
                    if gap > allowed {
                        prev = obstacle;
                    }
                    *v = prev;
                } else if *v == footprint {
                    // A footprint is no observation: the ray keeps the state it had before the
                    // object, and may carry it `max_shadow_fill_m` into the object's shadow (the
                    // shadow of a car is long at any range; walls behind it show above it).
                    gap = 0;
                    allowed = max_shadow;
                } else {
                    prev = *v;
                    gap = 0;
                    allowed = carry[k];
                }
            }
        }
        let states = (0..n * n)
            .map(|i| {
                let s = if work[i] == unknown { polar[self.cell_bin[i] as usize] } else { work[i] };
                CellState::of(s == ground || s == footprint, self.visibility.visible[i]) as u8
            })
            .collect();
        Ok(FreespaceMap { grid: self.grid, states })
    }

    /// [`Self::classify`] then [`Self::complete`].
    pub fn build(
        &self,
        points: &PointColumns,
        ground: &GroundPlane,
        movable: &[Box3<Vehicle>],
    ) -> FreespaceMap {
        self.build_with_raw(points, ground, movable).1
    }

    /// [`Self::build`], also returning the raw classification.
    pub fn build_with_raw(
        &self,
        points: &PointColumns,
        ground: &GroundPlane,
        movable: &[Box3<Vehicle>],
    ) -> (RawGrid, FreespaceMap) {
        let raw = self.classify(points, ground, movable);
        let map = match self.complete(&raw) {
            Ok(m) => m,
            // `classify` always returns this builder's grid size.
            Err(_) => FreespaceMap::all_invalid(self.grid),
        };
        (raw, map)
    }
}

/// The constants of the per-point passes in f32: the grid's, the ground plane's and the height
/// bands'.
#[derive(Clone, Copy)]
struct F32Setup {
    half: f32,
    inv_cell: f32,
    nf: f32,
    plane: [f32; 4],
    tol: f32,
    o_lo: f32,
    o_hi: f32,
    h_hi: f32,
}

impl F32Setup {
    fn new(grid: Grid, cfg: &FreespaceConfig, ground: &GroundPlane) -> Self {
        Self {
            half: grid.half_extent_m() as f32,
            inv_cell: (1.0 / grid.cell_m) as f32,
            nf: grid.cells as f32,
            plane: ground.to_array().map(|v| v as f32),
            tol: cfg.ground_tolerance_m as f32,
            o_lo: cfg.obstacle_min_height_m as f32,
            o_hi: cfg.obstacle_max_height_m as f32,
            h_hi: cfg.overhang_max_height_m as f32,
        }
    }
}

/// The grown boxes that may reach each cell (CSR), for the point-in-box test of classification.
struct CellBoxes {
    boxes: Vec<GrownBox>,
    start: Vec<u32>,
    entries: Vec<(u32, bool)>,
}

impl CellBoxes {
    fn list(&self, cell: usize) -> &[(u32, bool)] {
        &self.entries[self.start[cell] as usize..self.start[cell + 1] as usize]
    }

    /// Whether some box may reach `cell`.
    fn any(&self, cell: usize) -> bool {
        self.start[cell + 1] > self.start[cell]
    }

    /// Whether `p`, in `cell`, is inside one of the grown boxes.
    fn contains(&self, cell: usize, p: DVec3) -> bool {
        self.list(cell).iter().any(|&(k, full)| {
            let b = &self.boxes[k as usize];
            if full { b.contains_z(p.z) } else { b.contains(p) }
        })
    }
}

/// ⌊v⌋ for 0 ≤ v < 2²² with float operations only (vectorisable, unlike a saturating cast):
/// adding and removing 2²³ rounds to the nearest integer, one less when that rounded up, and
/// the bits of the result plus 2²³ hold it. Other inputs give an unspecified value.
#[inline]
fn floor_index(v: f32) -> u32 {
    const M: f32 = 8_388_608.0;
    let r = (v + M) - M;
    let f = if r > v { r - 1.0 } else { r };
    (f + M).to_bits().wrapping_sub(M.to_bits())
}

/// Grow `Obstacle` cells by `d` cells in every direction (separable max filter on a 0/1 mask:
/// shifted-row ORs, then whole-row ORs, both vectorisable).
fn dilate_obstacles(states: &[u8], n: usize, d: usize) -> Vec<u8> {
    let obstacle = RawState::Obstacle as u8;
    if d == 0 || n == 0 {
        return states.to_vec();
    }
    let mask: Vec<u8> = states.iter().map(|v| u8::from(*v == obstacle)).collect();
    let or_into = |dst: &mut [u8], src: &[u8]| dst.iter_mut().zip(src).for_each(|(a, b)| *a |= *b);
    let mut rows = mask.clone();
    for (src, dst) in mask.chunks_exact(n).zip(rows.chunks_exact_mut(n)) {
        for k in 1..=d.min(n - 1) {
            or_into(&mut dst[k..], &src[..n - k]);
            or_into(&mut dst[..n - k], &src[k..]);
        }
    }
    let mut grown = rows.clone();
    for (r, dst) in grown.chunks_exact_mut(n).enumerate() {
        for rr in r.saturating_sub(d)..=(r + d).min(n - 1) {
            if rr != r {
                or_into(dst, &rows[rr * n..(rr + 1) * n]);
            }
        }
    }
    states.iter().zip(&grown).map(|(s, g)| if *g != 0 { obstacle } else { *s }).collect()
}

/// A completed freespace map: one [`CellState`] per cell, row-major, on a [`Grid`].
#[derive(Clone, Debug, PartialEq)]
pub struct FreespaceMap {
    grid: Grid,
    states: Vec<u8>,
}

impl FreespaceMap {
    /// Build a map in one call: visibility from `cameras`, then classify and complete. For many
    /// frames of one rig, make a [`FreespaceBuilder`] once instead (the visibility mask and the
    /// polar tables are the expensive part).
    pub fn build(
        points: &PointColumns,
        ground: &GroundPlane,
        movable: &[Box3<Vehicle>],
        cameras: &[WaymoCameraModel],
        cfg: &FreespaceConfig,
    ) -> Result<Self, FreespaceError> {
        Ok(FreespaceBuilder::for_rig(cfg, cameras, ground)?.build(points, ground, movable))
    }

    /// A map from row-major [`CellState`] values.
    pub fn from_states(cells: usize, cell_m: f64, states: Vec<u8>) -> Result<Self, FreespaceError> {
        if states.len() != cells * cells {
            return Err(FreespaceError::SizeMismatch { expected: cells, got: states.len() });
        }
        if let Some(i) = states.iter().position(|v| CellState::from_u8(*v).is_none()) {
            return Err(FreespaceError::InvalidValue {
                what: "freespace",
                value: states[i],
                row: i / cells,
                col: i % cells,
            });
        }
        Ok(Self { grid: Grid { cells, cell_m }, states })
    }

    fn all_invalid(grid: Grid) -> Self {
        Self { grid, states: vec![CellState::HiddenInvalid as u8; grid.cells * grid.cells] }
    }

    /// The grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// Cells per side.
    pub fn cells(&self) -> usize {
        self.grid.cells
    }

    /// Cell side (m).
    pub fn cell_m(&self) -> f64 {
        self.grid.cell_m
    }

    /// Row-major [`CellState`] values.
    pub fn states(&self) -> &[u8] {
        &self.states
    }

    /// The state of cell (r, c); `HiddenInvalid` outside the grid.
    pub fn state(&self, r: usize, c: usize) -> CellState {
        if r >= self.grid.cells || c >= self.grid.cells {
            return CellState::HiddenInvalid;
        }
        CellState::from_u8(self.states[r * self.grid.cells + c]).unwrap_or(CellState::HiddenInvalid)
    }

    /// The state at (x, y) (vehicle frame, m); `HiddenInvalid` outside the grid.
    pub fn state_at(&self, x: f64, y: f64) -> CellState {
        self.grid.cell_of(x, y).map_or(CellState::HiddenInvalid, |(r, c)| self.state(r, c))
    }

    /// Whether an object may be placed at (x, y): its cell is [`CellState::Valid`].
    pub fn is_free(&self, x: f64, y: f64) -> bool {
        self.state_at(x, y) == CellState::Valid
    }

    /// The cell holding (x, y).
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        self.grid.cell_of(x, y)
    }

    /// The centre (x, y) of cell (r, c).
    pub fn cell_center(&self, r: usize, c: usize) -> (f64, f64) {
        self.grid.cell_center(r, c)
    }

    /// How many cells are in state `s`.
    pub fn count(&self, s: CellState) -> usize {
        self.states.iter().filter(|v| **v == s as u8).count()
    }

    /// The [`CellState::Valid`] cells (r, c), row-major: what placement samples from.
    pub fn valid_cells(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let n = self.grid.cells;
        self.states
            .iter()
            .enumerate()
            .filter(|(_, v)| **v == CellState::Valid as u8)
            .map(move |(i, _)| (i / n, i % n))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn floor_index_is_the_floor() {
        for v in [0.0f32, 0.25, 0.5, 0.999_999, 1.0, 1.5, 2.5, 3.0, 127.999, 255.5, 4_000_000.5] {
            assert_eq!(super::floor_index(v), v.floor() as u32, "{v}");
        }
        let mut x = 1u32;
        for _ in 0..100_000 {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let v = (x >> 8) as f32 / 256.0 * 3.7;
            assert_eq!(super::floor_index(v), v.floor() as u32, "{v}");
        }
    }
}
