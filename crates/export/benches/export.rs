//! `ringaug epochs` speed on one core: one training sample written end to end (recompose with
//! the default settings, rig perturbation included, lay out, JPEG-encode and write five
//! 352×800 views and the info part), next to its parts measured in the same run: the JPEG
//! encoding of five views alone, and plain copying of five JPEG files of that size (what a
//! pre-cached epoch costs a loader that only copies).
//!
//! Run: `cargo bench -p ringaug-export --bench export`. The database is built on the spot from
//! a 4-frame synthetic segment (cameras at half size, rectified to 800 px like real frames).
#![allow(clippy::unwrap_used, missing_docs)]

use divan::{Bencher, black_box};
use ringaug_decompose::build::NoProgress;
use ringaug_decompose::{Stages, build_segment};
use ringaug_export::epochs::write_sample;
use ringaug_export::{EpochsJob, Extras, Shard, Size, Stage, ViewLayout, ViewOptions};
use ringaug_recompose::{Database, RecomposeConfig, Recomposer, SampleKey};
use ringaug_synth::{SynthConfig, generate_segment};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

fn main() {
    divan::main();
}

struct Fixture {
    dir: tempfile::TempDir,
    recomposer: Recomposer,
    pool: rayon::ThreadPool,
    views: Vec<(ViewLayout, Vec<u8>)>,
    jpegs: Vec<std::path::PathBuf>,
}

const SIZE: Size = Size { height_px: 352, width_px: 800 };

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg =
            SynthConfig { frames: 4, seed: 3, scale: 0.5, write_truth: false, ..SynthConfig::default() };
        let out = generate_segment(dir.path(), &cfg).unwrap();
        let db = dir.path().join("db");
        build_segment(&out.tfrecord, &db, &Stages::default(), false, &NoProgress).unwrap();
        let recomposer = Recomposer::new(Database::open(&db).unwrap(), RecomposeConfig::default()).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let scene = recomposer.database().load_scene(1, false).unwrap();
        let views: Vec<(ViewLayout, Vec<u8>)> = scene
            .cameras
            .iter()
            .map(|c| {
                let l = ViewLayout::new(&c.cam, SIZE);
                (l, l.rgb(&c.rgb))
            })
            .collect();
        let src = dir.path().join("src");
        std::fs::create_dir_all(&src).unwrap();
        let jpegs = views
            .iter()
            .enumerate()
            .map(|(k, (l, rgb))| {
                let p = src.join(format!("{k}.jpg"));
                let bytes =
                    ringaug_decode::encode::jpeg_rgb(l.camera.width_px, l.camera.height_px, rgb, 90).unwrap();
                std::fs::write(&p, bytes).unwrap();
                p
            })
            .collect();
        Fixture { dir, recomposer, pool, views, jpegs }
    })
}

/// One training sample end to end, as `ringaug epochs --jobs 1` writes it (a new index each
/// time, cycling over the database's frames and epochs, so no file is rewritten).
#[divan::bench(sample_count = 12)]
fn epochs_one_sample(b: Bencher) {
    let f = fixture();
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let job = EpochsJob {
        out: f.dir.path().join("epochs"),
        epochs: u64::MAX,
        seed: 0,
        shard: Shard { index: 0, count: 1 },
        jobs: 1,
        stage: Stage::Full,
        views: ViewOptions { size: SIZE, jpeg_quality: 90, extras: Extras::default() },
        clips: false,
    };
    let n = f.recomposer.len() as u64;
    b.bench(|| {
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        f.pool.install(|| write_sample(&f.recomposer, &job, k / n, k % n).unwrap());
    });
}

/// The recomposed sample alone (no layout, no encoding, no writing).
#[divan::bench(sample_count = 12)]
fn recompose_one_sample(b: Bencher) {
    let f = fixture();
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = f.recomposer.len() as u64;
    b.bench(|| {
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        f.pool.install(|| black_box(f.recomposer.sample(SampleKey::new(0, k / n, k % n)).unwrap()));
    });
}

/// JPEG encoding of five 352×800 views (quality 90, 4:2:0).
#[divan::bench(sample_count = 30)]
fn jpeg_encode_five_views(b: Bencher) {
    let f = fixture();
    b.bench(|| {
        for (l, rgb) in &f.views {
            black_box(
                ringaug_decode::encode::jpeg_rgb(l.camera.width_px, l.camera.height_px, rgb, 90).unwrap(),
            );
        }
    });
}

/// Plain copying of five JPEG files of that size.
#[divan::bench(sample_count = 30)]
fn copy_five_jpegs(b: Bencher) {
    let f = fixture();
    let out = f.dir.path().join("copies");
    std::fs::create_dir_all(&out).unwrap();
    b.bench(|| {
        for (k, p) in f.jpegs.iter().enumerate() {
            std::fs::copy(p, out.join(format!("{k}.jpg"))).unwrap();
        }
    });
}
