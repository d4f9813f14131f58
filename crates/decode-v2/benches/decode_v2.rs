//! v2 (Parquet) decode against v1 (TFRecord) decode of the same synthetic segment, in one run.
//!
//! Run: `cargo bench -p ringaug-decode-v2 --bench decode_v2`. A 10-frame synthetic segment at
//! full camera resolution with all five LiDARs is generated once, written as v1 and converted to
//! v2; each variant reads the whole segment into ring frames, and the `_points` variants also
//! decode every LiDAR return into vehicle-frame points (v1 inflates its zlib matrices there, v2
//! has them decompressed already). Bytes per second count the files read.
#![allow(clippy::unwrap_used, missing_docs)]

use divan::counter::{BytesCount, ItemsCount};
use divan::{Bencher, black_box};
use ringaug_decode::{FrameReader, ReaderOptions, point_positions};
use ringaug_decode_v2::{Dataset, convert_tfrecord};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FRAMES: usize = 10;

struct Fixture {
    _dir: tempfile::TempDir,
    tfrecord: PathBuf,
    root: PathBuf,
    segment: String,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg = ringaug_synth::SynthConfig {
            frames: FRAMES,
            seed: 3,
            scale: 1.0,
            write_truth: false,
            ..Default::default()
        };
        let out = ringaug_synth::generate_segment(dir.path(), &cfg).unwrap();
        let root = dir.path().join("v2");
        let converted = convert_tfrecord(&out.tfrecord, &root).unwrap();
        Fixture { tfrecord: out.tfrecord, root, segment: converted.segment, _dir: dir }
    })
}

fn tree_bytes(path: &Path) -> u64 {
    if path.is_file() {
        return std::fs::metadata(path).unwrap().len();
    }
    std::fs::read_dir(path).unwrap().map(|e| tree_bytes(&e.unwrap().path())).sum()
}

fn main() {
    let f = fixture();
    eprintln!(
        "segment {}: v1 {} bytes, v2 {} bytes ({} frames)",
        f.segment,
        tree_bytes(&f.tfrecord),
        tree_bytes(&f.root),
        FRAMES
    );
    divan::main();
}

fn v1(points: bool) {
    for frame in FrameReader::open(&fixture().tfrecord, ReaderOptions::default()).unwrap() {
        let frame = frame.unwrap();
        if points {
            black_box(point_positions(&frame).unwrap());
        }
        black_box(frame);
    }
}

fn v2(points: bool) {
    let f = fixture();
    for frame in Dataset::open(&f.root).unwrap().frames(&f.segment).unwrap() {
        let frame = frame.unwrap();
        if points {
            black_box(point_positions(&frame).unwrap());
        }
        black_box(frame);
    }
}

#[divan::bench(sample_count = 10)]
fn v1_frames(b: Bencher) {
    b.counter(BytesCount::new(tree_bytes(&fixture().tfrecord))).bench(|| v1(false));
}

#[divan::bench(sample_count = 10)]
fn v2_frames(b: Bencher) {
    b.counter(BytesCount::new(tree_bytes(&fixture().root))).bench(|| v2(false));
}

#[divan::bench(sample_count = 10)]
fn v1_frames_points(b: Bencher) {
    b.counter(ItemsCount::new(FRAMES)).bench(|| v1(true));
}

#[divan::bench(sample_count = 10)]
fn v2_frames_points(b: Bencher) {
    b.counter(ItemsCount::new(FRAMES)).bench(|| v2(true));
}
