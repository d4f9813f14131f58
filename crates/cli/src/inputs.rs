//! What `--input` and the file arguments may name: a v1 segment file (`.tfrecord`), a folder of
//! them, or a Waymo v2 dataset root (`<root>/<component>/<segment>.parquet`), whose segments are
//! its inputs.

use anyhow::Context as _;
use ringaug_decode_v2::Dataset;
use std::path::{Path, PathBuf};

/// One segment to read.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Input {
    /// A v1 TFRecord.
    V1(PathBuf),
    /// A segment of a v2 dataset root.
    V2 {
        /// The root.
        root: PathBuf,
        /// The segment.
        segment: String,
    },
}

impl Input {
    /// The name used in messages and in the database manifest: the file, or for a v2 segment
    /// `<root>/*/<segment>.parquet` (its components).
    pub fn label(&self) -> PathBuf {
        match self {
            Input::V1(path) => path.clone(),
            Input::V2 { root, segment } => root.join("*").join(format!("{segment}.parquet")),
        }
    }
}

/// The segments that `paths` name, sorted by label, each once. A folder is a v2 root when it
/// holds component folders with Parquet files; its `.tfrecord` files are inputs too.
pub fn expand(paths: &[PathBuf]) -> anyhow::Result<Vec<Input>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let before = out.len();
            if Dataset::looks_like_root(p) {
                let dataset = Dataset::open(p)?;
                out.extend(
                    dataset.segments().iter().map(|s| Input::V2 { root: p.clone(), segment: s.clone() }),
                );
            }
            out.extend(tfrecords_in(p)?.into_iter().map(Input::V1));
            anyhow::ensure!(
                out.len() > before,
                "{}: holds no .tfrecord file and is no Waymo v2 dataset root (no component folders such as camera_image/ with <segment>.parquet files)",
                p.display()
            );
        } else {
            out.push(Input::V1(p.clone()));
        }
    }
    out.sort_by_key(Input::label);
    out.dedup();
    Ok(out)
}

fn tfrecords_in(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = e.with_context(|| format!("reading {}", dir.display()))?.path();
        if path.extension().is_some_and(|x| x == "tfrecord") {
            out.push(path);
        }
    }
    Ok(out)
}
