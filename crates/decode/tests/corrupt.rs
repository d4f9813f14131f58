//! Corrupt and truncated input: every case gives a located error, none panics, and with
//! skipping on the reader continues past a bad record.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use ringaug_decode::tfrecord::{self, RecordErrorKind, masked_crc32c};
use ringaug_decode::{DecodeError, FrameReader, ReaderOptions, RecordWriter};
use std::path::{Path, PathBuf};

fn sample_bytes() -> Vec<u8> {
    std::fs::read(common::sample_path()).unwrap()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn frames(path: &Path, skip: bool) -> Vec<Result<ringaug_decode::RingFrame, DecodeError>> {
    let options = ReaderOptions { skip_corrupt: skip, ..ReaderOptions::default() };
    FrameReader::open(path, options).unwrap().collect()
}

/// Three copies of the sample's payload, framed by our writer.
fn three_records() -> (Vec<u8>, Vec<u64>) {
    let payload = tfrecord::open(&common::sample_path(), ReaderOptions::default())
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .data;
    let mut w = RecordWriter::new(Vec::new());
    let mut offsets = Vec::new();
    for _ in 0..3 {
        offsets.push(w.bytes());
        w.write(&payload).unwrap();
    }
    (w.into_inner().unwrap(), offsets)
}

#[test]
fn known_crc_vectors() {
    assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
    let bytes = sample_bytes();
    assert_eq!(&bytes[0..8], &[0xb6, 0x17, 0x21, 0, 0, 0, 0, 0]);
    assert_eq!(masked_crc32c(&bytes[0..8]), 0xB139_BD58);
    assert_eq!(&bytes[8..12], &[0x58, 0xbd, 0x39, 0xb1]);
}

#[test]
fn writer_reproduces_the_sample_bytes() {
    let bytes = sample_bytes();
    let payload = &bytes[12..bytes.len() - 4];
    let mut w = RecordWriter::new(Vec::new());
    w.write(payload).unwrap();
    assert_eq!(w.into_inner().unwrap(), bytes);
}

#[test]
fn flipped_bytes_are_located() {
    let dir = tempfile::tempdir().unwrap();
    let original = sample_bytes();
    let n = original.len();
    // Length field, length CRC, payload start/middle/end, data CRC.
    let mut positions = vec![0, 3, 7, 8, 11, 12, 13, n / 2, n - 5, n - 4, n - 1];
    positions.extend((1..60).map(|i| i * (n / 61)));
    for pos in positions {
        let mut bytes = original.clone();
        bytes[pos] ^= 0x5a;
        let path = write(dir.path(), "flipped.tfrecord", &bytes);
        let results = frames(&path, false);
        let err = results
            .iter()
            .find_map(|r| r.as_ref().err())
            .unwrap_or_else(|| panic!("flip at {pos} not detected"));
        let msg = err.to_string();
        assert!(msg.contains("flipped.tfrecord") && msg.contains("byte offset 0"), "flip at {pos}: {msg}");
        match err {
            DecodeError::Record(e) => match (&e.kind, pos) {
                // The first header of the file: indistinguishable from a file of another kind.
                (RecordErrorKind::NotTfrecord { .. }, 0..=11) | (RecordErrorKind::TooLong { .. }, 0..=7) => {}
                (RecordErrorKind::DataCrc { .. }, 12..) => {}
                (kind, _) => panic!("flip at {pos}: unexpected {kind:?}"),
            },
            DecodeError::Frame { .. } => panic!("flip at {pos} passed the CRC"),
        }
    }
}

#[test]
fn truncations_are_located() {
    let dir = tempfile::tempdir().unwrap();
    let original = sample_bytes();
    let n = original.len();
    for cut in [1, 7, 11, 12, 13, 1000, n / 2, n - 4, n - 1] {
        let path = write(dir.path(), "cut.tfrecord", &original[..cut]);
        let results = frames(&path, true);
        assert_eq!(results.len(), 1, "cut at {cut}");
        let err = results[0].as_ref().err().unwrap();
        // Shorter than one header: not a TFRecord file; longer: a record cut short.
        assert!(
            matches!(err, DecodeError::Record(e) if match e.kind {
                RecordErrorKind::NotTfrecord { .. } => cut < 12,
                RecordErrorKind::Truncated { .. } => cut >= 12,
                _ => false,
            }),
            "cut at {cut}: {err}"
        );
        assert_eq!(err.offset(), 0);
        assert!(err.to_string().contains("cut.tfrecord"));
    }
    // An empty file is a clean, empty segment.
    let path = write(dir.path(), "empty.tfrecord", &[]);
    assert!(frames(&path, false).is_empty());
}

#[test]
fn absurd_length_is_rejected_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let len = (1u64 << 46).to_le_bytes();
    let mut bytes = len.to_vec();
    bytes.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    bytes.extend_from_slice(&[0u8; 64]);
    let path = write(dir.path(), "huge.tfrecord", &bytes);
    let results = frames(&path, false);
    let err = results[0].as_ref().err().unwrap();
    assert!(
        matches!(err, DecodeError::Record(e) if matches!(e.kind, RecordErrorKind::TooLong { .. })),
        "{err}"
    );
}

#[test]
fn skipping_continues_past_a_bad_payload() {
    let dir = tempfile::tempdir().unwrap();
    let (mut bytes, offsets) = three_records();
    let bad = offsets[1] as usize + 5000;
    bytes[bad] ^= 0xff;
    let path = write(dir.path(), "three.tfrecord", &bytes);

    let skipped = frames(&path, true);
    assert_eq!(skipped.len(), 3);
    assert!(skipped[0].is_ok() && skipped[2].is_ok());
    assert_eq!(skipped[1].as_ref().err().unwrap().offset(), offsets[1]);
    assert!(skipped[1].as_ref().err().unwrap().to_string().contains(&format!("byte offset {}", offsets[1])));

    let strict = frames(&path, false);
    assert_eq!(strict.len(), 2);
    assert!(strict[0].is_ok() && strict[1].is_err());
}

#[test]
fn skipping_resyncs_after_a_bad_length() {
    let dir = tempfile::tempdir().unwrap();
    let (mut bytes, offsets) = three_records();
    bytes[offsets[1] as usize + 2] ^= 0x01;
    let path = write(dir.path(), "resync.tfrecord", &bytes);
    let skipped = frames(&path, true);
    let oks = skipped.iter().filter(|r| r.is_ok()).count();
    assert_eq!(oks, 2, "{skipped:?}");
    assert_eq!(skipped[1].as_ref().err().unwrap().offset(), offsets[1]);
    assert!(skipped.last().unwrap().is_ok());
}

#[test]
fn bad_protobuf_with_good_framing_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = RecordWriter::new(Vec::new());
    w.write(&[0xff; 40]).unwrap();
    let path = write(dir.path(), "garbage.tfrecord", &w.into_inner().unwrap());
    let results = frames(&path, false);
    let err = results[0].as_ref().err().unwrap();
    assert!(matches!(err, DecodeError::Frame { .. }));
    assert!(err.to_string().contains("garbage.tfrecord: record 0 at byte offset 0"), "{err}");
}

#[test]
fn missing_file_is_named() {
    let err =
        FrameReader::open(Path::new("/nonexistent/x.tfrecord"), ReaderOptions::default()).err().unwrap();
    assert!(err.to_string().contains("/nonexistent/x.tfrecord"));
}
