//! Decomposition speed: one ring frame (five cameras rectified to 800 px, depth completion,
//! ground, masks, object models, empty scenes, freespace) on one core.
//!
//! Run: `cargo bench -p ringaug-decompose --bench build`. Frames per second per core = 1 / time.
#![allow(clippy::unwrap_used, missing_docs)]

use divan::{Bencher, black_box};
use ringaug_decode::{FrameReader, ReaderOptions, RingFrame};
use ringaug_decompose::build::MapCache;
use ringaug_decompose::{Stages, process_frame};
use ringaug_synth::{SynthConfig, generate_segment};

fn main() {
    divan::main();
}

fn frame() -> (tempfile::TempDir, RingFrame) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig { frames: 1, seed: 5, scale: 0.5, write_truth: false, ..SynthConfig::default() };
    let out = generate_segment(dir.path(), &cfg).unwrap();
    let f = FrameReader::open(&out.tfrecord, ReaderOptions::default()).unwrap().next().unwrap().unwrap();
    (dir, f)
}

/// One frame on a single thread (the rectification maps cached, as within a segment).
#[divan::bench(sample_count = 5)]
fn ring_frame_one_core(b: Bencher) {
    let (_dir, f) = frame();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let stages = Stages::default();
    let maps = MapCache::default();
    pool.install(|| process_frame(&f, 0, &stages, &maps).unwrap());
    b.bench(|| pool.install(|| black_box(process_frame(&f, 0, &stages, &maps).unwrap())));
}
