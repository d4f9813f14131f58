//! Every frame of a list of segment files, with bad files and records reported and counted.

use ringaug_decode::{FrameReader, ReaderOptions, RingFrame};
use std::path::{Path, PathBuf};

/// Call `f` on every decodable frame of `files`. A file that cannot be opened or a record that
/// cannot be decoded is printed and counted, not fatal; an error from `f` stops everything.
/// Returns the number of bad inputs.
pub fn each_frame(
    files: &[PathBuf],
    options: ReaderOptions,
    mut f: impl FnMut(&Path, RingFrame) -> anyhow::Result<()>,
) -> anyhow::Result<usize> {
    let mut errors = 0usize;
    for file in files {
        if let Err(e) = std::fs::metadata(file) {
            eprintln!("error: {}: cannot read it: {e}", file.display());
            errors += 1;
            continue;
        }
        let reader = match FrameReader::open(file, options) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("error: {e}");
                errors += 1;
                continue;
            }
        };
        let mut frames = 0usize;
        for frame in reader {
            match frame {
                Ok(frame) => {
                    frames += 1;
                    f(file, frame)?;
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    errors += 1;
                }
            }
        }
        if frames == 0 && errors == 0 {
            eprintln!("error: {}: no frames (an empty file)", file.display());
            errors += 1;
        }
    }
    Ok(errors)
}
