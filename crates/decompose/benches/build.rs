//! Decomposition speed: one ring frame (five cameras rectified to 800 px, depth completion,
//! ground, masks, object models, empty scenes, freespace) on one core.
//!
//! Run: `cargo bench -p ringaug-decompose --bench build`. Frames per second per core = 1 / time.
//! Two inputs: the synthetic frame at half the Waymo camera size (960 px wide, the default of
//! `ringaug synth`) and at full size (1920 × 1280 and 1920 × 886, as real frames): the full-size
//! JPEGs cost more to decode, everything after rectification is the same work. `jpeg_decode_only`
//! is plain decoding of the full-size frame's five JPEGs, for a ratio measured in the same run.
//! `segment_one_core` is the whole `ringaug build` of a 6-frame half-size segment on one thread,
//! from its file to a finished database: reading, the per-rig set-up (rectification maps,
//! freespace tables), every stage, encoding and atomic writes.
#![allow(clippy::unwrap_used, missing_docs)]

use divan::{Bencher, black_box};
use ringaug_decode::{FrameReader, ReaderOptions, RingFrame, jpeg};
use ringaug_decompose::build::{MapCache, NoProgress};
use ringaug_decompose::{Stages, build_segment, process_frame};
use ringaug_synth::{SynthConfig, generate_segment};
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn frame(scale: f64) -> RingFrame {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig { frames: 1, seed: 5, scale, write_truth: false, ..SynthConfig::default() };
    let out = generate_segment(dir.path(), &cfg).unwrap();
    FrameReader::open(&out.tfrecord, ReaderOptions::default()).unwrap().next().unwrap().unwrap()
}

fn full_size() -> &'static RingFrame {
    static F: OnceLock<RingFrame> = OnceLock::new();
    F.get_or_init(|| frame(1.0))
}

/// One frame on a single thread (the rectification maps cached, as within a segment).
fn one_core(b: Bencher, f: &RingFrame) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let stages = Stages::default();
    let maps = MapCache::default();
    pool.install(|| process_frame(f, 0, &stages, &maps).unwrap());
    b.bench(|| pool.install(|| black_box(process_frame(f, 0, &stages, &maps).unwrap())));
}

/// Half-size cameras (960 px wide).
#[divan::bench(sample_count = 10)]
fn ring_frame_one_core(b: Bencher) {
    one_core(b, &frame(0.5));
}

/// Full-size cameras (1920 px wide), as real Waymo frames.
#[divan::bench(sample_count = 10)]
fn ring_frame_full_size_one_core(b: Bencher) {
    one_core(b, full_size());
}

/// Nineteen processed half-size frames of one segment.
fn nineteen_frames() -> &'static (Vec<RingFrame>, Vec<ringaug_decompose::build::FrameProducts>) {
    static F: OnceLock<(Vec<RingFrame>, Vec<ringaug_decompose::build::FrameProducts>)> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg =
            SynthConfig { frames: 19, seed: 5, scale: 0.5, write_truth: false, ..SynthConfig::default() };
        let out = generate_segment(dir.path(), &cfg).unwrap();
        let frames: Vec<RingFrame> = FrameReader::open(&out.tfrecord, ReaderOptions::default())
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        let (stages, maps) = (Stages::default(), MapCache::default());
        let products =
            frames.iter().enumerate().map(|(i, f)| process_frame(f, i, &stages, &maps).unwrap()).collect();
        (frames, products)
    })
}

/// The empty scenes of one frame filled from the frames before and after it (the default
/// `fill_history_frames`, 9, on either side: 18 frames), on one thread: compare with
/// `ring_frame_one_core`, the rest of the frame's work.
#[divan::bench(sample_count = 10)]
fn fill_from_eighteen_frames(b: Bencher) {
    let (frames, products) = nineteen_frames();
    let cfg = Stages::default().build;
    assert_eq!(cfg.fill_history_frames, 9);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let mut window = ringaug_decompose::fill::FrameWindow::default();
    for (i, (f, p)) in frames.iter().zip(products).enumerate() {
        window.push(ringaug_decompose::fill::StaticFrame::of(i, f.global_from_vehicle, &p.cameras));
    }
    let sources = window.sources(9, &cfg);
    assert_eq!(sources.len(), 18);
    let params = ringaug_decompose::fill::params_of(&cfg);
    b.with_inputs(|| clone_products(&products[9])).bench_local_values(|mut p| {
        pool.install(|| {
            black_box(ringaug_decompose::fill::fill_frame(
                &mut p,
                &frames[9].global_from_vehicle,
                &sources,
                &params,
            ))
        })
    });
}

fn clone_products(p: &ringaug_decompose::build::FrameProducts) -> ringaug_decompose::build::FrameProducts {
    ringaug_decompose::build::FrameProducts {
        cameras: p.cameras.clone(),
        ground: p.ground,
        objects: Vec::new(),
        rejected: p.rejected,
        freespace: None,
    }
}

/// Plain full decoding of the full-size frame's five camera JPEGs.
#[divan::bench(sample_count = 10)]
fn jpeg_decode_only(b: Bencher) {
    let f = full_size();
    b.bench(|| {
        for view in f.cameras.values() {
            black_box(jpeg::decode(&view.jpeg).unwrap());
        }
    });
}

/// The whole build of a 6-frame half-size segment on one thread (time / 6 = time per frame),
/// with `stages`.
fn segment(b: Bencher, stages: &Stages) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig { frames: 6, seed: 5, scale: 0.5, write_truth: false, ..SynthConfig::default() };
    let out = generate_segment(dir.path(), &cfg).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let mut run = 0;
    b.bench_local(|| {
        run += 1;
        let db = dir.path().join(format!("db{run}"));
        pool.install(|| black_box(build_segment(&out.tfrecord, &db, stages, false, &NoProgress).unwrap()))
    });
}

/// The default settings: each freespace map also takes the static returns of the frames around
/// it (here every third frame of six; 20 neighbours in a long segment, see the freespace bench),
/// and each empty scene the pixels the other frames saw (here five; 18 in a long segment, see
/// `fill_from_eighteen_frames`).
#[divan::bench(sample_count = 5)]
fn segment_one_core(b: Bencher) {
    segment(b, &Stages::default());
}

/// The same with every frame alone (`[freespace] history_frames = 0`, `[build]
/// fill_history_frames = 0`), as the build was before it used the whole segment: the ratio of
/// the two is what the segment's other frames cost.
#[divan::bench(sample_count = 5)]
fn segment_one_core_frames_alone(b: Bencher) {
    let mut stages = Stages::default();
    stages.freespace.history_frames = 0;
    stages.build.fill_history_frames = 0;
    segment(b, &stages);
}

/// A large object model's source pixels: 360 × 360 of one camera (130k points, the size of the
/// largest synthetic vehicle), a few holes.
fn large_model_pixels() -> (Vec<[u16; 3]>, Vec<f32>) {
    let pixels: Vec<[u16; 3]> = (0..360u16)
        .flat_map(|r| (0..360u16).map(move |c| [0, c, r]))
        .filter(|p| (p[1] * 7 + p[2] * 3) % 97 != 0)
        .collect();
    let footprints = pixels.iter().map(|p| 0.01 + f32::from(p[1] % 5) * 1e-4).collect();
    (pixels, footprints)
}

/// What a model costs when first used, per level: its mesh from the source pixels ...
#[divan::bench(sample_count = 20)]
fn model_mesh(b: Bencher) {
    let (pixels, footprints) = large_model_pixels();
    let p = ringaug_db::ModelParams::default();
    b.bench(|| black_box(ringaug_db::model::mesh_from_pixels(&pixels, &footprints, &p)));
}

/// ... and the rim of that mesh.
#[divan::bench(sample_count = 20)]
fn model_rim(b: Bencher) {
    let (pixels, footprints) = large_model_pixels();
    let p = ringaug_db::ModelParams::default();
    let t = ringaug_db::model::mesh_from_pixels(&pixels, &footprints, &p);
    b.bench(|| black_box(ringaug_db::model::rim_vertices(pixels.len(), &t)));
}
