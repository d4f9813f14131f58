//! The database the recomposition tests share: two synthetic segments built by `ringaug build`,
//! cached on disk so that every test process (nextest runs one per test) reuses one build.
#![allow(dead_code, clippy::unwrap_used)]

use ringaug_decompose::build::NoProgress;
use ringaug_decompose::{Stages, build_segment};
use ringaug_geometry::{Rigid3, Vehicle, World as WorldFrame};
use ringaug_synth::{SynthConfig, World, generate_segment, segment_name};
use std::path::{Path, PathBuf};

/// Seeds of the two segments.
pub const SEEDS: [u64; 2] = [11, 12];
/// Frames per segment.
pub const FRAMES: usize = 3;

fn config(seed: u64) -> SynthConfig {
    config_of(seed, FRAMES)
}

fn config_of(seed: u64, frames: usize) -> SynthConfig {
    SynthConfig { frames, seed, scale: 0.5, write_truth: false, ..SynthConfig::default() }
}

/// The database folder, built on first use (a new fixture version builds anew).
pub fn database() -> PathBuf {
    database_of("recompose-fixture-v25", &SEEDS, FRAMES)
}

/// Seeds of the two segments of the long database.
pub const LONG_SEEDS: [u64; 2] = [21, 22];
/// Frames per segment of the long database.
pub const LONG_FRAMES: usize = 20;

/// A database of two 20-frame segments (for figures over a couple of hundred samples).
pub fn long_database() -> PathBuf {
    database_of("recompose-long-fixture-v5", &LONG_SEEDS, LONG_FRAMES)
}

fn database_of(tag: &str, seeds: &[u64], frames: usize) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(tag);
    let db = root.join("db");
    if db.join("db.json").exists() {
        return db;
    }
    std::fs::create_dir_all(&root).unwrap();
    let work = tempfile::tempdir_in(&root).unwrap();
    let tmp_db = work.path().join("db");
    for &seed in seeds {
        let out = generate_segment(work.path(), &config_of(seed, frames)).unwrap();
        build_segment(&out.tfrecord, &tmp_db, &Stages::default(), false, &NoProgress).unwrap();
    }
    // Another process may have finished first; either copy is the same bytes.
    if std::fs::rename(&tmp_db, &db).is_err() {
        assert!(db.join("db.json").exists());
    }
    db
}

/// The synthetic world of a segment, by name.
pub fn world_of(segment: &str) -> World {
    let short = SEEDS.into_iter().map(|s| (s, FRAMES));
    let long = LONG_SEEDS.into_iter().map(|s| (s, LONG_FRAMES));
    let (seed, frames) =
        short.chain(long).find(|(s, f)| segment_name(&config_of(*s, *f)) == segment).unwrap();
    World::generate(seed, frames as f64 / 10.0)
}

/// The time and ego pose of frame `index` (the frame pose is mid-sweep).
pub fn pose(world: &World, index: usize) -> (f64, Rigid3<WorldFrame, Vehicle>) {
    let t = index as f64 / 10.0 + 0.05;
    (t, world.world_from_vehicle(t))
}

/// Copy a database folder (for tests that damage it).
pub fn copy_db(from: &Path, to: &Path) {
    for sub in ["", "scenes", "objects"] {
        std::fs::create_dir_all(to.join(sub)).unwrap();
        for e in std::fs::read_dir(from.join(sub)).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_file() {
                std::fs::copy(e.path(), to.join(sub).join(e.file_name())).unwrap();
            }
        }
    }
}
