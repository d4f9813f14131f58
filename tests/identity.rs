//! What the binary writes, to the byte, against checksums recorded before a change that is
//! meant to leave it alone (a refactor, a move between crates): two synthetic segments, the
//! database built from them, samples with and without rig perturbation (images, layers and their
//! JSON), two epochs for mmdet3d and the validation export. A change that is meant to move some
//! of it re-records the file (`RINGAUG_RECORD_IDENTITY=1`) and lists in its commit which files
//! moved and why.
#![allow(clippy::unwrap_used, missing_docs)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

mod common;
use common::tree;

/// The recorded checksums: one line per file, `crc32c length path`, sorted by path.
const RECORD: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/identity.txt");

/// Runs `ringaug ARGS` in `dir` (every path relative: the database records its inputs' paths)
/// and returns its standard output.
fn ringaug(dir: &Path, args: &[&str]) -> Vec<u8> {
    let out = Command::new(env!("CARGO_BIN_EXE_ringaug")).current_dir(dir).args(args).output().unwrap();
    assert!(out.status.success(), "ringaug {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
    out.stdout
}

/// Everything the chain writes, by path under `dir`.
fn write_everything(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::write(dir.join("small.toml"), "[build]\nworking_width_px = 320\n").unwrap();
    for seed in ["1", "2"] {
        ringaug(
            dir,
            &["synth", "--out", "seg", "--frames", "3", "--seed", seed, "--scale", "0.3", "--no-truth"],
        );
    }
    ringaug(dir, &["--config", "small.toml", "build", "--input", "seg", "--out", "db", "--jobs", "2"]);
    let mut stdout = BTreeMap::new();
    for (name, index, extra) in [("sample_1", "1", None), ("sample_4", "4", Some("--no-rig"))] {
        let mut args = vec!["--config", "small.toml", "sample", "--db", "db", "--index", index];
        args.extend(["--epoch", "2", "--seed", "7", "--png", name, "--json"]);
        args.extend(extra);
        stdout.insert(format!("{name}.stdout.json"), ringaug(dir, &args));
    }
    let layers = ["--size", "160x320", "--ids", "--observed"];
    let mut epochs = vec!["--config", "small.toml", "epochs", "--db", "db", "--out", "epochs"];
    epochs.extend(["--epochs", "2", "--seed", "5", "--jobs", "2"]);
    ringaug(dir, &[epochs.as_slice(), &layers].concat());
    let export = ["--config", "small.toml", "export", "--db", "db", "--out", "val"];
    ringaug(dir, &[export.as_slice(), &layers].concat());
    let mut all = tree(dir);
    all.extend(stdout);
    all
}

/// One line per file: its CRC32C, its length and its path.
fn checksums(files: &BTreeMap<String, Vec<u8>>) -> String {
    files
        .iter()
        .map(|(path, bytes)| format!("{:08x} {} {path}\n", crc32c::crc32c(bytes), bytes.len()))
        .collect()
}

#[test]
fn the_chain_writes_the_recorded_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let now = checksums(&write_everything(dir.path()));
    if std::env::var_os("RINGAUG_RECORD_IDENTITY").is_some() {
        std::fs::write(RECORD, &now).unwrap();
        return;
    }
    let recorded = std::fs::read_to_string(RECORD).unwrap();
    let (was, is): (BTreeMap<&str, &str>, BTreeMap<&str, &str>) = (by_path(&recorded), by_path(&now));
    let moved: Vec<String> = was
        .keys()
        .chain(is.keys().filter(|k| !was.contains_key(*k)))
        .filter(|k| was.get(*k) != is.get(*k))
        .map(|k| format!("  {k}: {} -> {}", was.get(k).unwrap_or(&"absent"), is.get(k).unwrap_or(&"absent")))
        .collect();
    assert!(was.len() > 100, "the record holds {} files", was.len());
    assert!(
        moved.is_empty(),
        "{} of {} files differ from tests/data/identity.txt (re-record with RINGAUG_RECORD_IDENTITY=1 only for a change meant to move them, and list them):\n{}",
        moved.len(),
        was.len(),
        moved.join("\n")
    );
}

/// `path -> "crc length"` of a record.
fn by_path(record: &str) -> BTreeMap<&str, &str> {
    record
        .lines()
        .filter_map(|l| l.split_at_checked(l.match_indices(' ').nth(1)?.0))
        .map(|(sum, path)| (&path[1..], sum))
        .collect()
}
