//! `ringaug convert`: Waymo v1 segments written as a v2 dataset root (Waymo's compat mapping),
//! for trying the v2 path on v1 data and for comparing the two readers.

use crate::inputs::Input;
use std::path::PathBuf;

/// Options of `ringaug convert`.
#[derive(clap::Args, Debug)]
pub struct ConvertArgs {
    /// Waymo v1 segment files (`.tfrecord`) or folders of them.
    #[arg(long = "input", required = true, num_args = 1.., value_name = "PATH")]
    pub inputs: Vec<PathBuf>,
    /// The v2 dataset root to write (`<root>/<component>/<segment>.parquet`).
    #[arg(long, value_name = "ROOT")]
    pub out: PathBuf,
}

/// Run `ringaug convert`; returns the number of segments that failed.
pub fn run(args: &ConvertArgs) -> anyhow::Result<usize> {
    let inputs = crate::inputs::expand(&args.inputs)?;
    let mut failed = 0;
    for input in &inputs {
        let Input::V1(path) = input else {
            eprintln!("error: {}: already a v2 segment", input.label().display());
            failed += 1;
            continue;
        };
        match ringaug_decode_v2::convert_tfrecord(path, &args.out) {
            Ok(c) => eprintln!(
                "{}: {} frames → {} component files under {}",
                c.segment,
                c.frames,
                c.files.len(),
                args.out.display()
            ),
            Err(e) => {
                eprintln!("error: {e}");
                failed += 1;
            }
        }
    }
    Ok(failed)
}
