//! Recomposition speed: one ring sample at the working resolution (five cameras, 800 px wide)
//! with 30 objects inserted into an empty scene, on one core, next to plain loading of the same
//! scene from the database (decoding its five JPEGs, depth and mask PNGs and empty-scene
//! patches) in the same run.
//!
//! Run: `cargo bench -p ringaug-recompose --bench recompose`. The database is built on the spot
//! from a 5-frame synthetic segment (`ringaug synth` defaults: cameras at half size, rectified to
//! 800 px like real frames). The narrow synthetic street cannot hold 30 objects under the
//! default rules, so the bench samples with the footprint test on the box centre only, up to 40
//! positions per object and τ_o = 1 (nothing rejected as hidden): every one of the 30 objects is
//! drawn into every camera it reaches, which is what the cost depends on. `sample_30_objects`
//! prints how many objects were placed.
#![allow(clippy::unwrap_used, missing_docs)]

use divan::{Bencher, black_box};
use ringaug_decompose::build::NoProgress;
use ringaug_decompose::{Stages, build_segment};
use ringaug_recompose::CameraRgbd;
use ringaug_recompose::{
    Database, FootprintCheck, Neighbours, RecomposeConfig, Recomposer, RewarpParams, RgbdView, RigConfig,
    RigMotion, SampleKey, rewarp_ring_with,
};
use ringaug_synth::{SynthConfig, generate_segment};
use std::sync::OnceLock;

fn main() {
    divan::main();
}

struct Fixture {
    _dir: tempfile::TempDir,
    recomposer: Recomposer,
    /// The default settings with every rig motion on (p_on = 1) and no bound (one re-render a
    /// sample): with the neighbouring frames (the default) and without.
    moved: [Recomposer; 2],
    /// The default settings (10–50 objects, τ_o drawn from {0.1, 0.3, 0.5, 0.7}), no rig motion.
    defaults: Recomposer,
    pool: rayon::ThreadPool,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg =
            SynthConfig { frames: 5, seed: 3, scale: 0.5, write_truth: false, ..SynthConfig::default() };
        let out = generate_segment(dir.path(), &cfg).unwrap();
        let db = dir.path().join("db");
        build_segment(&out.tfrecord, &db, &Stages::default(), false, &NoProgress).unwrap();
        let cfg = RecomposeConfig {
            r_empty: 1.0,
            min_objects: 30,
            max_objects: 30,
            attempt_factor: 40.0,
            footprint: FootprintCheck::Centre,
            occlusion_thresholds: vec![1.0],
            rig: RigConfig::off(),
            ..RecomposeConfig::default()
        };
        let recomposer = Recomposer::new(Database::open(&db).unwrap(), cfg).unwrap();
        let defaults = Recomposer::new(
            Database::open(&db).unwrap(),
            RecomposeConfig { rig: RigConfig::off(), ..RecomposeConfig::default() },
        )
        .unwrap();
        let moved = [1, 0].map(|neighbour_frames| {
            let rig = RigConfig { p_on: 1.0, max_unobserved: 1.0, neighbour_frames, ..RigConfig::default() };
            Recomposer::new(
                Database::open(&db).unwrap(),
                RecomposeConfig { rig, ..RecomposeConfig::default() },
            )
            .unwrap()
        });
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let s = pool.install(|| recomposer.sample(SampleKey::new(0, 0, 1)).unwrap());
        eprintln!(
            "sample: {} objects placed of {} wanted, {:?}",
            s.stats.placed, s.stats.wanted, s.stats.rejected
        );
        let placed: usize = pool.install(|| {
            DEFAULT_KEYS
                .iter()
                .map(|k| defaults.sample(SampleKey::new(0, k.0, k.1)).unwrap().stats.placed)
                .sum()
        });
        eprintln!("default settings: {placed} objects placed over {} keys", DEFAULT_KEYS.len());
        Fixture { _dir: dir, recomposer, moved, defaults, pool }
    })
}

/// The whole sample: load the empty scene, place 30 objects, render them into every camera with
/// the occlusion filter, write the labels.
#[divan::bench(sample_count = 20)]
fn sample_30_objects(b: Bencher) {
    let f = fixture();
    b.bench(|| f.pool.install(|| black_box(f.recomposer.sample(SampleKey::new(0, 0, 1)).unwrap())));
}

/// (epoch, index) of the keys of [`default_settings_16_samples`]: every frame, four epochs.
const DEFAULT_KEYS: [(u64, u64); 16] = {
    let mut k = [(0, 0); 16];
    let mut i = 0;
    while i < 16 {
        k[i] = ((i / 4) as u64, (i % 4) as u64);
        i += 1;
    }
    k
};

/// Sixteen samples under the default settings (raw and empty scenes as `r_empty` draws them,
/// 10–50 objects, τ_o drawn per sample), rig motion off: what a user's sample costs on average
/// (divide by 16).
#[divan::bench(sample_count = 10)]
fn default_settings_16_samples(b: Bencher) {
    let f = fixture();
    b.bench(|| {
        f.pool.install(|| {
            for k in DEFAULT_KEYS {
                black_box(f.defaults.sample(SampleKey::new(0, k.0, k.1)).unwrap());
            }
        })
    });
}

/// A sample of the middle frame under the default settings with every rig motion on (pitch,
/// roll and forward shift drawn in full), re-rendered once: with the neighbouring frames as
/// sources (frames 0 and 4, loaded for the sample) and from the sample's own cameras only.
#[divan::bench(sample_count = 10, args = ["neighbours", "own cameras"])]
fn sample_moved_rig(b: Bencher, sources: &str) {
    let f = fixture();
    let r = &f.moved[usize::from(sources != "neighbours")];
    b.bench(|| f.pool.install(|| black_box(r.sample(SampleKey::new(0, 0, RIG_FRAME)).unwrap())));
}

/// The frame the rig benches move (its neighbours at the default stride: frames 0 and 4).
const RIG_FRAME: u64 = 2;

/// Loading one neighbouring frame's static scene for the re-render (decoding, cutting out its
/// movable objects, posing its cameras).
#[divan::bench(sample_count = 20)]
fn load_static_views(b: Bencher) {
    let f = fixture();
    b.bench(|| {
        f.pool.install(|| black_box(f.recomposer.database().static_views(0, RIG_FRAME as usize, 2).unwrap()))
    });
}

/// Plain loading of the same scene: what any dataloader pays for a pre-cached sample.
#[divan::bench(sample_count = 20)]
fn plain_load_empty_scene(b: Bencher) {
    let f = fixture();
    b.bench(|| f.pool.install(|| black_box(f.recomposer.database().load_scene(1, true).unwrap())));
}

/// The raw scene (no empty-scene patches to paste).
#[divan::bench(sample_count = 20)]
fn plain_load_raw_scene(b: Bencher) {
    let f = fixture();
    b.bench(|| f.pool.install(|| black_box(f.recomposer.database().load_scene(1, false).unwrap())));
}

/// Decoding the five stored depth PNGs alone (part of plain loading).
#[divan::bench(sample_count = 20)]
fn decode_depth_pngs(b: Bencher) {
    let f = fixture();
    let db = f.recomposer.database();
    let (seg, rec) = db.frame_record(1).unwrap();
    let pack = db.root().join("scenes").join(format!("{}.pack", seg.name));
    let blobs: Vec<Vec<u8>> =
        rec.cameras.iter().map(|c| ringaug_db::read_blob(&pack, &c.depth).unwrap()).collect();
    b.bench(|| {
        for bytes in &blobs {
            black_box(image::load_from_memory_with_format(bytes, image::ImageFormat::Png).unwrap());
        }
    });
}

/// Decoding the five stored JPEGs alone.
#[divan::bench(sample_count = 20)]
fn decode_jpegs(b: Bencher) {
    let f = fixture();
    let db = f.recomposer.database();
    let (seg, rec) = db.frame_record(1).unwrap();
    let pack = db.root().join("scenes").join(format!("{}.pack", seg.name));
    let blobs: Vec<Vec<u8>> =
        rec.cameras.iter().map(|c| ringaug_db::read_blob(&pack, &c.rgb).unwrap()).collect();
    b.bench(|| {
        for bytes in &blobs {
            black_box(ringaug_decode::jpeg::decode(bytes).unwrap());
        }
    });
}

/// The largest model of the database rendered at its source pose into its source cameras.
#[divan::bench(sample_count = 30)]
fn render_largest_object(b: Bencher) {
    let f = fixture();
    let db = f.recomposer.database();
    let i = (0..db.objects().len()).max_by_key(|i| db.objects()[*i].record.figures.points).unwrap();
    let levels = db.model(i).unwrap();
    let o = &db.objects()[i];
    let (_, rec) = db.frame_record(o.record.frame).unwrap();
    let cams: Vec<_> = rec.cameras.iter().map(|c| ringaug_recompose::store::pinhole_of(c).unwrap()).collect();
    let params = ringaug_recompose::raster::RasterParams::default();
    eprintln!("largest object: {} points", levels.source().points.len());
    b.bench(|| {
        for cam in &cams {
            let cfb = cam.camera_from_vehicle() * o.box3.frame_from_box();
            black_box(ringaug_recompose::raster::render_object(levels.level(0).unwrap(), cam, &cfb, &params));
        }
    });
}

/// The stored scene's cameras as re-render inputs.
fn stored_views(scene: &ringaug_recompose::Scene) -> Vec<RgbdView<'_>> {
    scene.cameras.iter().map(CameraRgbd::view).collect()
}

/// Rig perturbation alone: the five cameras of the stored raw scene re-rendered from a rig
/// pitched 1°, rolled −1° and moved 1 m forward, from all five (mesh, points, ground plane,
/// propagation); and the same with the static scenes of frames 0 and 4 (loaded beforehand) into
/// the holes.
#[divan::bench(sample_count = 10, args = ["own cameras", "neighbours"])]
fn rewarp_ring_sample(b: Bencher, sources: &str) {
    let f = fixture();
    let db = f.recomposer.database();
    let frame = RIG_FRAME as usize;
    let scene = db.load_scene(frame, false).unwrap();
    let views = stored_views(&scene);
    let motion = RigMotion { pitch_deg: 1.0, roll_deg: -1.0, forward_m: 1.0, ..RigMotion::default() };
    let params = RewarpParams::default();
    let decimation = RigConfig::default().neighbour_decimation;
    let statics: Vec<CameraRgbd> = if sources == "neighbours" {
        [0, 4].iter().flat_map(|j| db.static_views(*j, frame, decimation).unwrap()).collect()
    } else {
        Vec::new()
    };
    let frames: Vec<RgbdView> = statics.iter().map(CameraRgbd::view).collect();
    let boxes: Vec<ringaug_geometry::Box3> = scene.movable.iter().map(|(_, b, _)| *b).collect();
    let neighbours = Neighbours { views: &frames, objects: &boxes, decimation };
    let pixels: usize = scene.cameras.iter().map(|c| c.depth.len()).sum();
    let out = rewarp_ring_with(&views, &neighbours, &motion, &scene.ground, &params).unwrap();
    let unobserved: usize = out.iter().map(|o| o.observed.iter().filter(|v| !**v).count()).sum();
    eprintln!("rewarp ({sources}): {pixels} pixels per ring sample, {unobserved} unobserved");
    b.bench(|| {
        f.pool.install(|| {
            black_box(rewarp_ring_with(&views, &neighbours, &motion, &scene.ground, &params).unwrap())
        })
    });
}

/// The same re-render on the GPU path (`--features gpu`), one ring per submission, and four
/// rings in one submission (divide by 4). The adapter is printed: Mesa's lavapipe or llvmpipe
/// are CPU renderers, whose timings are not GPU timings.
#[cfg(feature = "gpu")]
#[divan::bench(sample_count = 3, args = [1, 4])]
fn rewarp_ring_gpu(b: Bencher, rings: usize) {
    let f = fixture();
    let gpu = match ringaug_recompose::gpu::GpuRewarp::new() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("rewarp_ring_gpu skipped: {e}");
            return;
        }
    };
    eprintln!("gpu: {}", gpu.adapter());
    let scene = f.recomposer.database().load_scene(1, false).unwrap();
    let views = stored_views(&scene);
    let motion = RigMotion { pitch_deg: 1.0, roll_deg: -1.0, forward_m: 1.0, ..RigMotion::default() };
    let jobs: Vec<ringaug_recompose::gpu::RingJob> = (0..rings)
        .map(|_| ringaug_recompose::gpu::RingJob {
            views: &views,
            neighbours: Default::default(),
            motion: &motion,
            ground: &scene.ground,
        })
        .collect();
    let params = RewarpParams::default();
    b.bench(|| f.pool.install(|| black_box(gpu.rewarp_rings(&jobs, &params).unwrap())));
}
