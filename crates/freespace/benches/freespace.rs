//! Freespace map generation per frame on one core, on a synthetic frame (~600k LiDAR points,
//! five LiDARs, both returns, ~100 labels), from the f32 point columns that `ringaug build` and
//! `ringaug freespace` pass.
//!
//! Run: `cargo bench -p ringaug-freespace --bench freespace`. The library uses no threads;
//! divan runs each benchmark on one thread. `stream_points` (one pass summing the columns) is
//! the floor any per-point pass pays on this machine: compare the others with it.
#![allow(clippy::unwrap_used, missing_docs)]

use divan::{Bencher, black_box};
use ringaug_decode::{FrameReader, PointColumns, ReaderOptions, point_positions};
use ringaug_freespace::{
    FrameInput, FreespaceBuilder, FreespaceConfig, GroundConfig, GroundPlane, HistoryRule, HistoryWindow,
    ReadyFrame, fit_ground,
};
use ringaug_geometry::{Box3, DVec3, Global, Rigid3, Vehicle, WaymoCameraModel};
use ringaug_synth::{SynthConfig, generate_segment};
use std::sync::OnceLock;

struct Frame {
    points: PointColumns,
    labels: Vec<Box3<Vehicle>>,
    movable: Vec<Box3<Vehicle>>,
    cameras: Vec<WaymoCameraModel>,
    ground: GroundPlane,
}

fn frame() -> &'static Frame {
    static FRAME: OnceLock<Frame> = OnceLock::new();
    FRAME.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg =
            SynthConfig { frames: 1, seed: 1, scale: 0.1, write_truth: false, ..SynthConfig::default() };
        let out = generate_segment(dir.path(), &cfg).unwrap();
        let f = FrameReader::open(&out.tfrecord, ReaderOptions::default()).unwrap().next().unwrap().unwrap();
        let points = PointColumns::from_positions(&point_positions(&f).unwrap());
        let labels: Vec<_> = f.labels.iter().map(|l| l.box3).collect();
        let ground = fit_ground(&points, &labels, &GroundConfig::default());
        Frame {
            movable: ringaug_decode::movable_boxes(&f.labels),
            cameras: f.cameras.values().map(|c| c.model).collect(),
            points,
            labels,
            ground,
        }
    })
}

fn builder() -> &'static FreespaceBuilder {
    static B: OnceLock<FreespaceBuilder> = OnceLock::new();
    B.get_or_init(|| {
        let f = frame();
        FreespaceBuilder::for_rig(&FreespaceConfig::default(), &f.cameras, &f.ground).unwrap()
    })
}

fn main() {
    println!("{} points, {} movable boxes", frame().points.len(), frame().movable.len());
    let r = middle_of_window();
    println!(
        "multi-frame map: {} own returns kept, {} borrowed from {} frames",
        r.frame.points.len(),
        r.borrowed_points(),
        r.history.len()
    );
    divan::main();
}

/// The whole per-frame cost: ground fit, classification, polar completion, visibility.
#[divan::bench(sample_count = 50)]
fn frame_ground_and_map(b: Bencher) {
    let (f, builder, cfg) = (frame(), builder(), GroundConfig::default());
    b.bench(|| {
        let ground = fit_ground(&f.points, &f.labels, &cfg);
        black_box(builder.build(&f.points, &ground, &f.movable))
    });
}

/// What each frame adds for the multi-frame maps: its thinned own returns and its static
/// returns for the neighbours (two passes over its points).
#[divan::bench(sample_count = 50)]
fn frame_inputs(b: Bencher) {
    let (f, builder) = (frame(), builder());
    b.bench(|| {
        black_box(FrameInput::new(builder, 0, Rigid3::identity(), &f.points, f.ground, f.movable.clone()))
    });
}

/// The frame in the middle of a window of the default settings (30 frames either side, every
/// third: 20 neighbours), each neighbour this same frame at a pose 0.9 m per frame along x (the
/// ego at 9 m/s), so their static returns are as many as a real neighbour's.
fn middle_of_window() -> &'static ReadyFrame<()> {
    static R: OnceLock<ReadyFrame<()>> = OnceLock::new();
    R.get_or_init(|| {
        let (f, builder, cfg) = (frame(), builder(), FreespaceConfig::default());
        let mut window = HistoryWindow::new(HistoryRule::of(&cfg));
        let n = 2 * cfg.history_frames + 1;
        let mut ready = Vec::new();
        for k in 0..n {
            let pose =
                Rigid3::<Global, Vehicle>::from_yaw_translation(0.0, DVec3::new(0.9 * k as f64, 0.0, 0.0));
            let (input, evidence) =
                FrameInput::new(builder, 100_000 * k as i64, pose, &f.points, f.ground, f.movable.clone());
            ready.extend(window.push(input, evidence, ()));
        }
        ready.extend(window.finish());
        ready.swap_remove(cfg.history_frames)
    })
}

/// The map of a frame from its thinned own returns and its 20 neighbours' static returns (the
/// default settings), given the inputs: compare with `map_only`.
#[divan::bench(sample_count = 50)]
fn map_with_history(b: Bencher) {
    let (r, builder) = (middle_of_window(), builder());
    assert_eq!(r.history.len(), 20);
    b.bench(|| black_box(r.build(builder)));
}

/// The map alone (given the ground plane).
#[divan::bench(sample_count = 50)]
fn map_only(b: Bencher) {
    let (f, builder) = (frame(), builder());
    b.bench(|| black_box(builder.build(&f.points, &f.ground, &f.movable)));
}

/// Classification alone (the pass over the points).
#[divan::bench(sample_count = 50)]
fn classify_only(b: Bencher) {
    let (f, builder) = (frame(), builder());
    b.bench(|| black_box(builder.classify(&f.points, &f.ground, &f.movable)));
}

/// Polar completion and visibility alone.
#[divan::bench(sample_count = 50)]
fn complete_only(b: Bencher) {
    let (f, builder) = (frame(), builder());
    let raw = builder.classify(&f.points, &f.ground, &f.movable);
    b.bench(|| black_box(builder.complete(&raw).unwrap()));
}

/// The ground fit alone.
#[divan::bench(sample_count = 50)]
fn ground_only(b: Bencher) {
    let (f, cfg) = (frame(), GroundConfig::default());
    b.bench(|| black_box(fit_ground(&f.points, &f.labels, &cfg)));
}

/// The floor: one pass reading every point's three coordinates.
#[divan::bench(sample_count = 50)]
fn stream_points(b: Bencher) {
    let p = &frame().points;
    b.bench(|| {
        black_box(p.x.iter().zip(&p.y).zip(&p.z).fold(0.0f32, |a, ((x, y), z)| a + x.max(*y).max(*z)))
    });
}

/// Once per rig: visibility mask and polar look-up tables.
#[divan::bench(sample_count = 10)]
fn builder_per_rig(b: Bencher) {
    let f = frame();
    b.bench(|| {
        black_box(FreespaceBuilder::for_rig(&FreespaceConfig::default(), &f.cameras, &f.ground).unwrap())
    });
}
