//! Freespace maps of synthetic segments against the true occupancy (`bev_occupancy.png`).
//!
//! Precision: of the cells the map calls `Valid`, the share that is truly free. Recall: of the
//! truly free cells within 50 m whose ground some camera sees, the share the map calls `Valid`.
//! "Sees" means inside some camera's image and nothing on the 2D line of sight from the vehicle
//! origin: no static obstacle and no movable object of the truth (a movable footprint itself
//! counts as seen, its box being labelled). A second, harder recall ignores occlusion by movable
//! objects (their LiDAR shadows on the road count as missed): printed, not asserted. With
//! footprints counted as ground (the empty-scene map) "truly free" is truth 0 or 2 (a movable
//! footprint); with footprints occupied (the raw-scene map) it is truth 0 only.
#![allow(clippy::unwrap_used, missing_docs)]

use ringaug_decode::{FrameReader, PointColumns, ReaderOptions, point_cloud};
use ringaug_freespace::{
    CellState, FootprintMode, FreespaceBuilder, FreespaceConfig, FreespaceMap, GroundConfig, fit_ground,
    movable_boxes, render_png,
};
use ringaug_synth::{BEV_CELL_M, BEV_CELLS, SynthConfig, generate_segment};
use std::path::PathBuf;

#[derive(Default, Debug)]
struct Counts {
    valid: usize,
    valid_true: usize,
    free_visible_50: usize,
    free_visible_50_found: usize,
    free_in_image_50: usize,
    free_in_image_50_found: usize,
}

impl Counts {
    fn add(&mut self, map: &FreespaceMap, truth: &[u8], free: impl Fn(u8) -> bool) {
        let g = map.grid();
        for r in 0..g.cells {
            for c in 0..g.cells {
                let (x, y) = g.cell_center(r, c);
                let s = map.state(r, c);
                let t = free(truth[r * g.cells + c]);
                if s == CellState::Valid {
                    self.valid += 1;
                    self.valid_true += usize::from(t);
                }
                if t && s.is_visible() && x.hypot(y) <= 50.0 && line_of_sight(truth, g, x, y, true) {
                    self.free_visible_50 += 1;
                    self.free_visible_50_found += usize::from(s == CellState::Valid);
                }
                if t && s.is_visible() && x.hypot(y) <= 50.0 && line_of_sight(truth, g, x, y, false) {
                    self.free_in_image_50 += 1;
                    self.free_in_image_50_found += usize::from(s == CellState::Valid);
                }
            }
        }
    }
    fn precision(&self) -> f64 {
        self.valid_true as f64 / self.valid.max(1) as f64
    }
    fn recall(&self) -> f64 {
        self.free_visible_50_found as f64 / self.free_visible_50.max(1) as f64
    }
    fn recall_through_movers(&self) -> f64 {
        self.free_in_image_50_found as f64 / self.free_in_image_50.max(1) as f64
    }
    fn merge(&mut self, b: &Self) {
        self.valid += b.valid;
        self.valid_true += b.valid_true;
        self.free_visible_50 += b.free_visible_50;
        self.free_visible_50_found += b.free_visible_50_found;
        self.free_in_image_50 += b.free_in_image_50;
        self.free_in_image_50_found += b.free_in_image_50_found;
    }
}

/// Whether the segment from the vehicle origin to (x, y) crosses no static obstacle of the truth
/// and, with `movers`, no movable object unless (x, y) is itself on one (a sensor at the origin
/// could see the cell's ground). Cells behind buildings are free in the truth but no sensor sees
/// them, so they are left out of the recall.
fn line_of_sight(truth: &[u8], g: ringaug_freespace::Grid, x: f64, y: f64, movers: bool) -> bool {
    let Some((r0, c0)) = g.cell_of(x, y) else { return false };
    let blocks_movers = movers && truth[r0 * g.cells + c0] != 2;
    let steps = (x.hypot(y) / 0.1).ceil() as usize;
    (0..steps).all(|i| {
        let t = i as f64 / steps as f64;
        g.cell_of(x * t, y * t).is_none_or(|(r, c)| {
            let v = truth[r * g.cells + c];
            v != 1 && !(blocks_movers && v == 2)
        })
    })
}

/// Errors of `map` against `truth`: green true valid, red false valid, blue missed (free,
/// visible, within 50 m, in sight), grey the rest.
fn error_png(map: &FreespaceMap, truth: &[u8], free: impl Fn(u8) -> bool) -> image::RgbImage {
    let g = map.grid();
    let n = g.cells as u32;
    image::RgbImage::from_fn(n * 3, n * 3, |u, v| {
        let (r, c) = ((v / 3) as usize, (u / 3) as usize);
        let (x, y) = g.cell_center(r, c);
        let t = free(truth[r * g.cells + c]);
        let s = map.state(r, c);
        image::Rgb(if s == CellState::Valid {
            if t { [70, 180, 85] } else { [255, 0, 0] }
        } else if t && s.is_visible() && x.hypot(y) <= 50.0 && line_of_sight(truth, g, x, y, true) {
            [40, 80, 230]
        } else if truth[r * g.cells + c] == 1 {
            [60, 60, 60]
        } else {
            [150, 150, 150]
        })
    })
}

fn truth_png(truth: &[u8]) -> image::RgbImage {
    let n = BEV_CELLS as u32;
    image::RgbImage::from_fn(n * 3, n * 3, |u, v| {
        image::Rgb(match truth[((v / 3) * n + u / 3) as usize] {
            0 => [70, 180, 85],
            1 => [165, 45, 45],
            _ => [230, 200, 40],
        })
    })
}

fn check_segment(seed: u64, frames: usize) {
    let dir = tempfile::tempdir().unwrap();
    let synth = SynthConfig { frames, seed, scale: 0.1, write_truth: true, ..SynthConfig::default() };
    let out = generate_segment(dir.path(), &synth).unwrap();
    let truth_dir = out.truth_dir.unwrap();
    let ground_cfg = GroundConfig::default();
    let empty_cfg = FreespaceConfig::default();
    let raw_cfg = FreespaceConfig { footprints: FootprintMode::Occupied, ..FreespaceConfig::default() };
    assert_eq!((empty_cfg.cells, empty_cfg.cell_m), (BEV_CELLS, BEV_CELL_M));
    let (mut empty_counts, mut raw_counts) = (Counts::default(), Counts::default());
    let mut builders: Option<(FreespaceBuilder, FreespaceBuilder)> = None;
    let png_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("freespace");
    std::fs::create_dir_all(&png_dir).unwrap();
    for (i, frame) in FrameReader::open(&out.tfrecord, ReaderOptions::default()).unwrap().enumerate() {
        let frame = frame.unwrap();
        let points = point_cloud(&frame).unwrap();
        let all_boxes: Vec<_> = frame.labels.iter().map(|l| l.box3).collect();
        let ground = fit_ground(&points, &all_boxes, &ground_cfg);
        assert!(!ground.fallback, "{ground:?}");
        assert!(ground.inliers > 5_000, "{ground:?}");
        let cameras: Vec<_> = frame.cameras.values().map(|c| c.model).collect();
        let (empty_b, raw_b) = builders.get_or_insert_with(|| {
            (
                FreespaceBuilder::for_rig(&empty_cfg, &cameras, &ground).unwrap(),
                FreespaceBuilder::for_rig(&raw_cfg, &cameras, &ground).unwrap(),
            )
        });
        let movable = movable_boxes(&frame.labels);
        let columns = PointColumns::from_points(&points);
        let empty_map = empty_b.build(&columns, &ground, &movable);
        let raw_map = raw_b.build(&columns, &ground, &movable);
        let truth =
            image::open(truth_dir.join(format!("frame_{i:04}/bev_occupancy.png"))).unwrap().to_luma8();
        let truth = truth.into_raw();
        let (mut e, mut r) = (Counts::default(), Counts::default());
        e.add(&empty_map, &truth, |t| t == 0 || t == 2);
        r.add(&raw_map, &truth, |t| t == 0);
        eprintln!(
            "seed {seed} frame {i}: {} points, ground {:?} (tilt {:.3}°, {} inliers), visible {:.1}% | \
             empty-scene map: precision {:.4} recall {:.4} ({} valid) | raw-scene map: precision {:.4} \
             recall {:.4} ({} valid)",
            points.len(),
            ground.to_array().map(|v| (v * 1e4).round() / 1e4),
            ground.tilt_rad().to_degrees(),
            ground.inliers,
            100.0 * empty_b.visibility().fraction(),
            e.precision(),
            e.recall(),
            e.valid,
            r.precision(),
            r.recall(),
            r.valid
        );
        empty_counts.merge(&e);
        raw_counts.merge(&r);
        if i == 0 {
            let stem = format!("seed{seed}_frame{i}");
            render_png(&empty_map, &movable).save(png_dir.join(format!("{stem}_freespace.png"))).unwrap();
            render_png(&raw_map, &movable).save(png_dir.join(format!("{stem}_freespace_raw.png"))).unwrap();
            error_png(&empty_map, &truth, |t| t == 0 || t == 2)
                .save(png_dir.join(format!("{stem}_errors.png")))
                .unwrap();
            truth_png(&truth).save(png_dir.join(format!("{stem}_truth.png"))).unwrap();
            // The stored form reads back identically.
            let bytes = empty_map.to_png_bytes().unwrap();
            assert_eq!(FreespaceMap::from_png_bytes(&bytes, 0.4).unwrap(), empty_map);
        }
    }
    eprintln!(
        "seed {seed} ({frames} frames): empty-scene map precision {:.4} recall {:.4} (through movers \
         {:.4}); raw-scene map precision {:.4} recall {:.4} (through movers {:.4}); PNGs in {}",
        empty_counts.precision(),
        empty_counts.recall(),
        empty_counts.recall_through_movers(),
        raw_counts.precision(),
        raw_counts.recall(),
        raw_counts.recall_through_movers(),
        png_dir.display()
    );
    for (name, c) in [("empty-scene", &empty_counts), ("raw-scene", &raw_counts)] {
        assert!(c.precision() >= 0.99, "{name} precision {:.4} ({c:?})", c.precision());
        assert!(c.recall() >= 0.8, "{name} recall {:.4} ({c:?})", c.recall());
    }
}

#[test]
fn synthetic_seed_1_matches_truth() {
    check_segment(1, 3);
}

#[test]
fn synthetic_seed_7_matches_truth() {
    check_segment(7, 3);
}
