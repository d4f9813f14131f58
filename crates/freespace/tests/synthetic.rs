//! Freespace maps of synthetic segments against the true occupancy (`bev_occupancy.png`), over
//! every frame of a 40-frame segment, on two seeds.
//!
//! Precision: of the cells the map calls `Valid`, the share that is truly free. Recall: of the
//! truly free cells within 50 m that some camera's frustum covers and no *static* obstacle of the
//! truth hides from the vehicle origin (the 2D line of sight; cells behind buildings are free in
//! the truth but no sensor of this frame sees them), the share the map calls `Valid`. Ground a
//! movable object hides is counted: the multi-frame maps exist to find it in other frames.
//! Printed beside it: the same recall of single-frame maps (each frame's own LiDAR, as the maps
//! were built before they had a history), and the easier recall that also leaves out every cell
//! whose line of sight crosses a movable object. With footprints counted as ground (the
//! empty-scene map) "truly free" is truth 0 or 2 (a movable footprint); with footprints occupied
//! (the raw-scene map) it is truth 0 only.
#![allow(clippy::unwrap_used, missing_docs)]

use ringaug_decode::{FrameReader, PointColumns, ReaderOptions, point_cloud};
use ringaug_freespace::{
    CellState, FootprintMode, FrameInput, FreespaceBuilder, FreespaceConfig, FreespaceMap, GroundConfig,
    HistoryRule, HistoryWindow, fit_ground, render_png,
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
/// visible, within 50 m, no static obstacle in the way), grey the rest.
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
        } else if t && s.is_visible() && x.hypot(y) <= 50.0 && line_of_sight(truth, g, x, y, false) {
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

/// One frame's truth, inputs and single-frame builders.
struct Truthful {
    truth: Vec<u8>,
    single: (FreespaceMap, FreespaceMap),
    builders: std::sync::Arc<(FreespaceBuilder, FreespaceBuilder)>,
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
    assert!(empty_cfg.history_frames > 0, "the default builds maps from several frames");
    // (multi-frame, single-frame) counts of the empty-scene and the raw-scene maps.
    let (mut empty_counts, mut raw_counts) =
        ((Counts::default(), Counts::default()), (Counts::default(), Counts::default()));
    let mut per_frame: Vec<(f64, f64)> = Vec::new();
    let mut builders = None;
    let png_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("freespace");
    std::fs::create_dir_all(&png_dir).unwrap();
    let mut window = HistoryWindow::new(HistoryRule::of(&empty_cfg));
    let mut ready = Vec::new();
    for (i, frame) in FrameReader::open(&out.tfrecord, ReaderOptions::default()).unwrap().enumerate() {
        let frame = frame.unwrap();
        let points = point_cloud(&frame).unwrap();
        let all_boxes: Vec<_> = frame.labels.iter().map(|l| l.box3).collect();
        let ground = fit_ground(&points, &all_boxes, &ground_cfg);
        assert!(!ground.fallback, "{ground:?}");
        assert!(ground.inliers > 5_000, "{ground:?}");
        let cameras: Vec<_> = frame.cameras.values().map(|c| c.model).collect();
        let b = builders
            .get_or_insert_with(|| {
                std::sync::Arc::new((
                    FreespaceBuilder::for_rig(&empty_cfg, &cameras, &ground).unwrap(),
                    FreespaceBuilder::for_rig(&raw_cfg, &cameras, &ground).unwrap(),
                ))
            })
            .clone();
        let truth = image::open(truth_dir.join(format!("frame_{i:04}/bev_occupancy.png")))
            .unwrap()
            .to_luma8()
            .into_raw();
        let all = PointColumns::from_points(&points);
        let movable = ringaug_decode::movable_boxes(&frame.labels);
        // Single-frame maps of every return, as before there was a history.
        let single = (b.0.build(&all, &ground, &movable), b.1.build(&all, &ground, &movable));
        let (input, evidence) =
            FrameInput::new(&b.0, frame.timestamp_micros, frame.global_from_vehicle, &all, ground, movable);
        // The thinned own returns classify as all of them do.
        assert_eq!(b.0.build(&input.points, &input.ground, &input.movable), single.0, "frame {i}");
        assert_eq!(b.1.build(&input.points, &input.ground, &input.movable), single.1, "frame {i}");
        ready.extend(window.push(input, evidence, Truthful { truth, single, builders: b }));
    }
    ready.extend(window.finish());
    assert_eq!(ready.len(), frames);
    for r in &ready {
        let (empty_b, raw_b) = (&r.payload.builders.0, &r.payload.builders.1);
        let truth = &r.payload.truth;
        let f = &r.frame;
        let maps =
            [(r.build(empty_b), r.payload.single.0.clone()), (r.build(raw_b), r.payload.single.1.clone())];
        let free_empty = |t: u8| t == 0 || t == 2;
        let free_raw = |t: u8| t == 0;
        let mut e = (Counts::default(), Counts::default());
        let mut w = (Counts::default(), Counts::default());
        e.0.add(&maps[0].0, truth, free_empty);
        e.1.add(&maps[0].1, truth, free_empty);
        w.0.add(&maps[1].0, truth, free_raw);
        w.1.add(&maps[1].1, truth, free_raw);
        eprintln!(
            "seed {seed} frame {}: {} own returns kept + {} borrowed ({} frames) | empty-scene map: precision {:.4} \
             recall {:.4} (single frame {:.4}) | raw-scene map: precision {:.4} recall {:.4} (single frame {:.4})",
            r.position,
            f.points.len(),
            r.borrowed_points(),
            r.history.len(),
            e.0.precision(),
            e.0.recall_through_movers(),
            e.1.recall_through_movers(),
            w.0.precision(),
            w.0.recall_through_movers(),
            w.1.recall_through_movers(),
        );
        per_frame.push((e.0.recall_through_movers(), w.0.recall_through_movers()));
        empty_counts.0.merge(&e.0);
        empty_counts.1.merge(&e.1);
        raw_counts.0.merge(&w.0);
        raw_counts.1.merge(&w.1);
        if r.position == frames / 2 {
            let stem = format!("seed{seed}_frame{}", r.position);
            render_png(&maps[0].0, &f.movable).save(png_dir.join(format!("{stem}_freespace.png"))).unwrap();
            render_png(&maps[1].0, &f.movable)
                .save(png_dir.join(format!("{stem}_freespace_raw.png")))
                .unwrap();
            error_png(&maps[0].0, truth, free_empty)
                .save(png_dir.join(format!("{stem}_errors.png")))
                .unwrap();
            error_png(&maps[0].1, truth, free_empty)
                .save(png_dir.join(format!("{stem}_errors_single_frame.png")))
                .unwrap();
            error_png(&maps[1].0, truth, free_raw)
                .save(png_dir.join(format!("{stem}_errors_raw.png")))
                .unwrap();
            truth_png(truth).save(png_dir.join(format!("{stem}_truth.png"))).unwrap();
            // The stored form reads back identically.
            let bytes = maps[0].0.to_png_bytes().unwrap();
            assert_eq!(FreespaceMap::from_png_bytes(&bytes, 0.4).unwrap(), maps[0].0);
        }
    }
    // The tail over frames: the worst and the 10th percentile.
    let tail = |k: usize| {
        let mut v: Vec<f64> = per_frame.iter().map(|p| if k == 0 { p.0 } else { p.1 }).collect();
        v.sort_by(f64::total_cmp);
        (v[0], v[v.len() / 10])
    };
    let worst = |k: usize| tail(k).0;
    let p10 = |k: usize| tail(k).1;
    eprintln!(
        "seed {seed} ({frames} frames): empty-scene map precision {:.4} recall {:.4} (p10 frame {:.4}, worst \
         {:.4}; single frame {:.4}; in sight past movers {:.4}); raw-scene map precision {:.4} recall {:.4} \
         (p10 frame {:.4}, worst {:.4}; single frame {:.4}; in sight past movers {:.4}); PNGs in {}",
        empty_counts.0.precision(),
        empty_counts.0.recall_through_movers(),
        p10(0),
        worst(0),
        empty_counts.1.recall_through_movers(),
        empty_counts.0.recall(),
        raw_counts.0.precision(),
        raw_counts.0.recall_through_movers(),
        p10(1),
        worst(1),
        raw_counts.1.recall_through_movers(),
        raw_counts.0.recall(),
        png_dir.display()
    );
    // Bars: the whole segment, its 10th-percentile frame and its worst frame (the last frames,
    // which only have frames before them).
    for (k, name, c, bar, p10_bar, worst_bar) in [
        (0, "empty-scene", &empty_counts.0, 0.80, 0.70, 0.65),
        (1, "raw-scene", &raw_counts.0, 0.70, 0.60, 0.55),
    ] {
        assert!(c.precision() >= 0.99, "{name} precision {:.4} ({c:?})", c.precision());
        let recall = c.recall_through_movers();
        assert!(recall >= bar, "{name} recall {recall:.4} ({c:?})");
        assert!(p10(k) >= p10_bar, "{name} p10 frame recall {:.4}", p10(k));
        assert!(worst(k) >= worst_bar, "{name} worst frame recall {:.4}", worst(k));
        let single = if k == 0 { &empty_counts.1 } else { &raw_counts.1 };
        assert!(recall > single.recall_through_movers() + 0.1, "{name}: history adds too little");
    }
}

#[test]
fn synthetic_seed_1_matches_truth() {
    check_segment(1, 40);
}

#[test]
fn synthetic_seed_7_matches_truth() {
    check_segment(7, 40);
}
