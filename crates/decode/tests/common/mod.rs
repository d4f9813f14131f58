//! Shared helpers for the decode tests.
#![allow(dead_code, clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;

/// The real Waymo frame in `../shared/data/` (override with `RINGAUG_SAMPLE`).
pub fn sample_path() -> PathBuf {
    if let Ok(p) = std::env::var("RINGAUG_SAMPLE") {
        return PathBuf::from(p);
    }
    let p =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/pvps_data_one_frame.tfrecord");
    assert!(p.exists(), "sample frame not found at {} (set RINGAUG_SAMPLE)", p.display());
    p
}
