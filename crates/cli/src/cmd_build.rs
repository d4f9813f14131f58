//! `ringaug build` and `ringaug db info`.

use crate::inputs::Input;
use crate::settings::Settings;
use anyhow::Context as _;
use ringaug_db::SegmentEntry;
use ringaug_decompose::{
    BuildError, FrameSource, Progress, Stages, already_built, build_segment, build_segment_from, info,
};
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `ringaug build`.
#[derive(clap::Args, Debug)]
pub struct BuildArgs {
    /// Waymo segments: v1 files (`.tfrecord`), folders of them, or v2 dataset roots
    /// (`<root>/<component>/<segment>.parquet`, every segment in it).
    #[arg(long = "input", required = true, num_args = 1.., value_name = "PATH")]
    pub inputs: Vec<PathBuf>,
    /// Database folder.
    #[arg(long, value_name = "DB")]
    pub out: PathBuf,
    /// Build only shard I of N (segments sorted by path; segment k goes to shard k mod N).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Sparse supervision: per track only its closest frame, plus `build.sparse_full_percent`
    /// of the segments fully annotated.
    #[arg(long)]
    pub sparse: bool,
}

/// Options of `ringaug db info`.
#[derive(clap::Args, Debug)]
pub struct DbInfoArgs {
    /// Database folder.
    pub db: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The frames of a v2 segment, for the database build.
struct V2Source {
    label: PathBuf,
    frames: ringaug_decode_v2::SegmentFrames,
    done: usize,
}

impl V2Source {
    fn open(root: &std::path::Path, segment: &str, label: PathBuf) -> Result<Self, BuildError> {
        let frames = ringaug_decode_v2::SegmentFrames::open(root, segment)
            .map_err(|e| BuildError::Read(Box::new(e)))?;
        for c in frames.missing() {
            eprintln!("note: {}: no {c} component", label.display());
        }
        Ok(V2Source { label, frames, done: 0 })
    }
}

impl FrameSource for V2Source {
    fn path(&self) -> &std::path::Path {
        &self.label
    }
    fn next_frame(&mut self) -> Option<Result<ringaug_decode::RingFrame, BuildError>> {
        let next = self.frames.next()?;
        self.done += 1;
        Some(next.map_err(|e| BuildError::Read(Box::new(e))))
    }
    fn fraction(&self) -> f64 {
        self.done as f64 / self.frames.frame_count().max(1) as f64
    }
}

fn build_one(
    input: &Input,
    out: &std::path::Path,
    stages: &Stages,
    sparse: bool,
    bar: &Bar,
) -> Result<SegmentEntry, BuildError> {
    match input {
        Input::V1(path) => build_segment(path, out, stages, sparse, bar),
        Input::V2 { root, segment } => {
            let mut source = V2Source::open(root, segment, input.label())?;
            build_segment_from(&mut source, out, stages, sparse, bar)
        }
    }
}

struct Bar {
    start: Instant,
    total_segments: usize,
    done_segments: std::sync::atomic::AtomicUsize,
}

impl Progress for Bar {
    fn frame(&self, segment: &str, done: usize, fraction: f64) {
        let secs = self.start.elapsed().as_secs_f64().max(1e-9);
        let rate = done as f64 / secs;
        let eta = if fraction > 0.0 { secs * (1.0 - fraction) / fraction } else { f64::NAN };
        let seg = self.done_segments.load(std::sync::atomic::Ordering::Relaxed) + 1;
        eprint!(
            "\r[{seg}/{}] {segment}: {done} frames, {rate:.2} frames/s, {:.0}% of file, ETA {eta:.0} s   ",
            self.total_segments,
            (fraction * 100.0).min(100.0)
        );
        let _ = std::io::stderr().flush();
    }
}

/// Run `ringaug build`; returns the number of segments that failed.
pub fn run(args: &BuildArgs, settings: &Settings) -> anyhow::Result<usize> {
    if let Some(n) = args.jobs {
        anyhow::ensure!(n >= 1, "--jobs must be at least 1");
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--jobs")?;
    }
    let mut all = crate::inputs::expand(&args.inputs)?;
    anyhow::ensure!(
        !all.is_empty(),
        "no segment to build: {} holds no .tfrecord file and no v2 segment",
        args.inputs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    );
    if let Some(s) = &args.shard {
        let shard: ringaug_core::Shard = s.parse()?;
        all = all.into_iter().enumerate().filter(|(k, _)| shard.owns(*k as u64)).map(|(_, p)| p).collect();
    }
    let stages = Stages {
        build: settings.build.clone(),
        ground: settings.ground.clone(),
        freespace: settings.freespace.clone(),
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    // What builds of this host that were killed left half-written.
    let removed = ringaug_decode::remove_stale_temporaries(&args.out)
        .with_context(|| format!("removing stale temporaries under {}", args.out.display()))?;
    if removed > 0 {
        eprintln!(
            "removed {removed} half-written file(s) of an interrupted build under {}",
            args.out.display()
        );
    }
    let bar = Bar { start: Instant::now(), total_segments: all.len(), done_segments: 0.into() };
    let mut failed = 0;
    for input in &all {
        if already_built(&args.out, &input.label())? {
            eprintln!("skip {} (already in {})", input.label().display(), args.out.display());
            bar.done_segments.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            continue;
        }
        let bar_start = Instant::now();
        match build_one(input, &args.out, &stages, args.sparse, &bar) {
            Ok(e) => eprintln!(
                "\r{}: {} frames, {} objects, {} bytes in {:.1} s{}",
                e.segment,
                e.frames,
                e.objects,
                e.bytes,
                bar_start.elapsed().as_secs_f64(),
                " ".repeat(20)
            ),
            Err(e) => {
                eprintln!("\rerror: {e}");
                failed += 1;
            }
        }
        bar.done_segments.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
    Ok(failed)
}

/// Run `ringaug db info`.
pub fn run_info(args: &DbInfoArgs) -> anyhow::Result<()> {
    let i = info(&args.db)?;
    if args.json {
        println!("{}", serde_json::to_string(&i)?);
    } else {
        println!(
            "{}: {} segments, {} frames, {} objects {:?}, {} freespace maps, {} bytes",
            args.db.display(),
            i.segments,
            i.frames,
            i.objects,
            i.objects_by_class,
            i.freespace_maps,
            i.bytes
        );
    }
    Ok(())
}
