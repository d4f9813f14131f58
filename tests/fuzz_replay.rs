//! Replays every fuzz corpus (`fuzz/corpus/<target>/`) and every crash found so far
//! (`fuzz/regressions/<target>/`) through the fuzz targets' bodies, on the stable toolchain: a
//! fixed crash that comes back fails here, in seconds, without `cargo fuzz`.
//!
//! `cargo nextest run -p ringaug --test fuzz_replay -- --ignored write_seeds` rewrites the
//! synthetic seed corpora (`tools/fuzz seeds` runs it).

#[allow(dead_code, clippy::all, clippy::unwrap_used)]
#[path = "../fuzz/src/lib.rs"]
mod bodies;

use std::path::{Path, PathBuf};

type Body = fn(&[u8]);

const TARGETS: [(&str, Body); 7] = [
    ("tfrecord", bodies::tfrecord),
    ("frame", bodies::frame),
    ("range_image", bodies::range_image),
    ("eval_json", bodies::eval_json),
    ("db", bodies::db),
    ("settings", bodies::settings),
    ("v2", bodies::v2),
];

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    out.sort();
    out
}

fn replay(target: &str, body: Body, kind: &str) -> usize {
    let inputs = files(&fuzz_dir().join(kind).join(target));
    for path in &inputs {
        let data = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let run = std::panic::catch_unwind(|| body(&data));
        assert!(run.is_ok(), "{target}: {} panics (len {})", path.display(), data.len());
    }
    inputs.len()
}

#[test]
fn every_corpus_replays_without_a_panic() {
    for (target, body) in TARGETS {
        let n = replay(target, body, "corpus");
        assert!(n >= 3, "{target}: {n} corpus files under fuzz/corpus/{target} (run tools/fuzz seeds)");
    }
}

#[test]
fn every_crash_found_so_far_stays_fixed() {
    for (target, body) in TARGETS {
        replay(target, body, "regressions");
    }
}

/// Writes the synthetic seeds (named by content hash, as libFuzzer names its corpus files).
#[test]
#[ignore = "writes fuzz/corpus; run by tools/fuzz seeds"]
fn write_seeds() {
    for (target, seeds) in bodies::seeds::all() {
        let dir = fuzz_dir().join("corpus").join(target);
        std::fs::create_dir_all(&dir).expect("corpus folder");
        for s in seeds {
            let name = format!("seed-{:08x}", crc32c::crc32c(&s));
            std::fs::write(dir.join(name), &s).expect("seed file");
        }
    }
}

/// Writes seeds from the real sample frame (`RINGAUG_SAMPLE`) into `target/fuzz-real/<target>`,
/// outside the repository (Waymo's dataset terms).
#[test]
#[ignore = "writes target/fuzz-real; run by tools/fuzz seeds"]
fn write_real_seeds() {
    let Some(sample) = std::env::var_os("RINGAUG_SAMPLE") else { return };
    let bytes = std::fs::read(&sample).expect("RINGAUG_SAMPLE");
    for (target, s) in bodies::seeds::real(&bytes) {
        let dir = fuzz_dir().join("../target/fuzz-real").join(target);
        std::fs::create_dir_all(&dir).expect("seed folder");
        std::fs::write(dir.join(format!("real-{:08x}", crc32c::crc32c(&s))), &s).expect("seed file");
    }
}
