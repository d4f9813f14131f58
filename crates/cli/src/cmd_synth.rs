//! `ringaug synth`: write a synthetic Waymo-format segment and its truth.

use anyhow::Context as _;
use ringaug_synth::{SynthConfig, generate_segment};
use std::path::PathBuf;

/// Options of `ringaug synth`.
#[derive(clap::Args, Debug)]
pub struct SynthArgs {
    /// Output folder: `<segment>.tfrecord` (v1) or `<component>/<segment>.parquet` (v2) and
    /// `<segment>.truth/` go here.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of frames (10 Hz).
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// Seed; the same seed gives the same bytes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Image scale relative to the real cameras (1.0 = 1920 px wide).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub scale: f64,
    /// Skip the truth folder.
    #[arg(long)]
    pub no_truth: bool,
    /// Waymo format: v1 (one TFRecord of `Frame`s) or v2 (Parquet components, converted from the
    /// same frames by Waymo's compat mapping).
    #[arg(long, value_enum, default_value_t = Format::V1)]
    pub format: Format,
}

/// The Waymo dataset format written.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// v1: `<segment>.tfrecord`.
    V1,
    /// v2: `<component>/<segment>.parquet`.
    V2,
}

/// Run `ringaug synth`.
pub fn run(args: &SynthArgs) -> anyhow::Result<PathBuf> {
    anyhow::ensure!(
        args.scale > 0.0 && args.scale <= 2.0,
        "--scale {}: must be in (0, 2] (1.0 = the real cameras' 1920 px width)",
        args.scale
    );
    anyhow::ensure!(args.frames >= 1, "--frames must be at least 1");
    let cfg = SynthConfig {
        frames: args.frames,
        seed: args.seed,
        scale: args.scale,
        write_truth: !args.no_truth,
        ..SynthConfig::default()
    };
    let start = std::time::Instant::now();
    let out = generate_segment(&args.out, &cfg)
        .with_context(|| format!("generating into {}", args.out.display()))?;
    eprintln!(
        "wrote {} ({} frames, {} labels, {} LiDAR points) in {:.1} s",
        out.tfrecord.display(),
        out.frames,
        out.labels,
        out.lidar_points,
        start.elapsed().as_secs_f64()
    );
    if let Some(t) = &out.truth_dir {
        eprintln!("truth in {}", t.display());
    }
    if args.format == Format::V1 {
        return Ok(out.tfrecord);
    }
    let converted = ringaug_decode_v2::convert_tfrecord(&out.tfrecord, &args.out)?;
    std::fs::remove_file(&out.tfrecord).with_context(|| format!("removing {}", out.tfrecord.display()))?;
    eprintln!(
        "converted to v2: {} component files under {} (segment {})",
        converted.files.len(),
        args.out.display(),
        converted.segment
    );
    Ok(args.out.clone())
}
