//! The real Waymo frame: its panoptic labels become the object masks, associated with the 3D
//! labels through the calibration.
#![allow(clippy::unwrap_used, missing_docs)]

use ringaug_decode::{FrameReader, ReaderOptions};
use ringaug_decompose::build::MapCache;
use ringaug_decompose::{Stages, process_frame};
use std::path::PathBuf;

fn sample() -> PathBuf {
    std::env::var("RINGAUG_SAMPLE").map(PathBuf::from).unwrap_or_else(|_| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/pvps_data_one_frame.tfrecord")
    })
}

#[test]
fn panoptic_segments_are_associated_with_the_3d_labels() {
    let frame = FrameReader::open(&sample(), ReaderOptions::default()).unwrap().next().unwrap().unwrap();
    let p = process_frame(&frame, 0, &Stages::default(), &MapCache::default()).unwrap();
    assert!(p.ground.fallback, "the sample has no LiDAR: the ground must be the flagged fallback");
    let mut pairs = 0;
    for c in &p.cameras {
        assert_eq!(c.cam.width_px, 800);
        let ids: std::collections::BTreeSet<u16> = c.mask.data.iter().copied().filter(|v| *v != 0).collect();
        eprintln!("{}: {} labelled objects masked from Waymo's panoptic labels", c.name, ids.len());
        pairs += ids.len();
    }
    assert!(pairs >= 15, "only {pairs} (object, camera) masks");
}
