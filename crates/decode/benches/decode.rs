//! Decode throughput on the real sample frame: records + protobuf against plain reading of the
//! same file, and JPEG decoding of a 1920×1280 image at full and reduced size.
//!
//! Run: `cargo bench -p ringaug-decode --bench decode`. Ratios are what to compare: every
//! variant runs in the same process on the same bytes.
#![allow(clippy::unwrap_used, missing_docs)]

use divan::counter::BytesCount;
use divan::{Bencher, black_box};
use ringaug_decode::{CameraName, FrameReader, ReaderOptions, RingFrame, jpeg};
use std::path::PathBuf;

fn sample() -> PathBuf {
    std::env::var("RINGAUG_SAMPLE").map(PathBuf::from).unwrap_or_else(|_| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/pvps_data_one_frame.tfrecord")
    })
}

fn file_len() -> u64 {
    std::fs::metadata(sample()).unwrap().len()
}

fn front_jpeg() -> Vec<u8> {
    let frame: RingFrame =
        FrameReader::open(&sample(), ReaderOptions::default()).unwrap().next().unwrap().unwrap();
    frame.camera(CameraName::Front).unwrap().jpeg.clone()
}

fn main() {
    divan::main();
}

/// Plain `std::fs::read` of the segment: the I/O floor.
#[divan::bench]
fn plain_read(b: Bencher) {
    let path = sample();
    b.counter(BytesCount::new(file_len())).bench(|| black_box(std::fs::read(&path).unwrap()));
}

/// TFRecord framing with both CRC checks, no protobuf.
#[divan::bench]
fn records_only(b: Bencher) {
    let path = sample();
    b.counter(BytesCount::new(file_len())).bench(|| {
        for r in ringaug_decode::tfrecord::open(&path, ReaderOptions::default()).unwrap() {
            black_box(r.unwrap());
        }
    });
}

/// Records + protobuf + typed frame (images stay JPEG, LiDAR stays compressed).
#[divan::bench]
fn records_and_protobuf(b: Bencher) {
    let path = sample();
    b.counter(BytesCount::new(file_len())).bench(|| {
        for f in FrameReader::open(&path, ReaderOptions::default()).unwrap() {
            black_box(f.unwrap());
        }
    });
}

/// JPEG decode of the 1920×1280 FRONT image at full size, and straight to 1/2, 1/4, 1/8.
#[divan::bench(args = [1, 2, 4, 8])]
fn jpeg_front_1920x1280(b: Bencher, reduction: u32) {
    let bytes = front_jpeg();
    b.bench(|| {
        if reduction == 1 {
            black_box(jpeg::decode(&bytes).unwrap())
        } else {
            black_box(jpeg::decode_reduced(&bytes, 1920 / reduction, 1280 / reduction).unwrap())
        }
    });
}

/// The naive alternative to the reduced decode: full decode, then a 1/4 resize.
#[divan::bench]
fn jpeg_front_full_then_resize_quarter(b: Bencher) {
    let bytes = front_jpeg();
    b.bench(|| {
        let full = jpeg::decode(&bytes).unwrap();
        black_box(image::imageops::resize(&full, 480, 320, image::imageops::FilterType::Triangle))
    });
}
