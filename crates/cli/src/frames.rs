//! Every frame of a list of segments (v1 files or v2 segments), with bad inputs and records
//! reported and counted.

use crate::inputs::Input;
use ringaug_decode::{FrameReader, ReaderOptions, RingFrame};
use std::path::Path;

/// Call `f` on every decodable frame of `inputs` (with the input's label). A file that cannot be
/// opened or a record that cannot be decoded is printed and counted, not fatal; an error from
/// `f` stops everything. A v2 segment stops at its first bad frame (its streams cannot be
/// resynchronised). Returns the number of bad inputs.
pub fn each_frame(
    inputs: &[Input],
    options: ReaderOptions,
    mut f: impl FnMut(&Path, RingFrame) -> anyhow::Result<()>,
) -> anyhow::Result<usize> {
    let mut errors = 0usize;
    for input in inputs {
        let label = input.label();
        let before = errors;
        let frames = match input {
            Input::V1(file) => v1_frames(file, options, &mut errors, &mut f)?,
            Input::V2 { root, segment } => v2_frames(root, segment, &label, &mut errors, &mut f)?,
        };
        if frames == 0 && errors == before {
            eprintln!("error: {}: no frames (an empty file)", label.display());
            errors += 1;
        }
    }
    Ok(errors)
}

fn v1_frames(
    file: &Path,
    options: ReaderOptions,
    errors: &mut usize,
    f: &mut impl FnMut(&Path, RingFrame) -> anyhow::Result<()>,
) -> anyhow::Result<usize> {
    if let Err(e) = std::fs::metadata(file) {
        eprintln!("error: {}: cannot read it: {e}", file.display());
        *errors += 1;
        return Ok(0);
    }
    match FrameReader::open(file, options) {
        Ok(reader) => drain(reader, file, errors, f),
        Err(e) => {
            eprintln!("error: {e}");
            *errors += 1;
            Ok(0)
        }
    }
}

/// Hand every frame to `f`, print and count every error; returns the frames handed.
fn drain<E: std::fmt::Display>(
    frames: impl Iterator<Item = Result<RingFrame, E>>,
    label: &Path,
    errors: &mut usize,
    f: &mut impl FnMut(&Path, RingFrame) -> anyhow::Result<()>,
) -> anyhow::Result<usize> {
    let mut n = 0usize;
    for frame in frames {
        match frame {
            Ok(frame) => {
                n += 1;
                f(label, frame)?;
            }
            Err(e) => {
                eprintln!("error: {e}");
                *errors += 1;
            }
        }
    }
    Ok(n)
}

fn v2_frames(
    root: &Path,
    segment: &str,
    label: &Path,
    errors: &mut usize,
    f: &mut impl FnMut(&Path, RingFrame) -> anyhow::Result<()>,
) -> anyhow::Result<usize> {
    match ringaug_decode_v2::SegmentFrames::open(root, segment) {
        Ok(reader) => drain(reader, label, errors, f),
        Err(e) => {
            eprintln!("error: {e}");
            *errors += 1;
            Ok(0)
        }
    }
}
