//! `ringaug inspect`: per-frame summaries, JSON, and PNG montages.

use crate::settings::Settings;
use anyhow::Context as _;
use ringaug_decode::{FrameSummary, ReaderOptions, point_cloud};
use ringaug_viz::{BevView, MontageOptions, bird_eye_view, camera_montage, write_png};
use std::path::{Path, PathBuf};

/// Options of `ringaug inspect`.
#[derive(clap::Args, Debug)]
pub struct InspectArgs {
    /// Waymo segments: v1 files (`.tfrecord`), folders of them, or v2 dataset roots
    /// (`<root>/<component>/<segment>.parquet`).
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Print one JSON object `{"frames": [...]}` instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write per frame a camera montage with projected boxes and a bird's-eye view here.
    #[arg(long, value_name = "DIR")]
    pub png: Option<PathBuf>,
    /// Report corrupt records and continue (overrides `decode.skip_corrupt`).
    #[arg(long)]
    pub skip_corrupt: bool,
}

fn write_pngs(dir: &Path, frame: &ringaug_decode::RingFrame, s: &Settings) -> anyhow::Result<()> {
    let i = &s.inspect;
    let stem = format!("{}_{}", frame.segment, frame.timestamp_micros);
    let opts =
        MontageOptions { scale: i.montage_scale, line_width: i.line_width_px, edge_samples: i.edge_samples };
    match camera_montage(frame, &opts) {
        Ok(montage) => {
            let path = dir.join(format!("{stem}_cameras.png"));
            write_png(&path, &montage).with_context(|| format!("writing {}", path.display()))?;
        }
        // A frame without camera images (LiDAR-only test files) still gets its bird's-eye view.
        Err(ringaug_viz::montage::VizError::NoCameras) => {
            eprintln!("note: {stem}: no camera images; only the bird's-eye view is drawn");
        }
        Err(e) => return Err(anyhow::Error::new(e).context(format!("montage of {stem}"))),
    }
    let points = point_cloud(frame).with_context(|| format!("LiDAR of {stem}"))?;
    let view = BevView { half_extent_m: i.bev_half_extent_m, px_per_m: i.bev_px_per_m };
    let path = dir.join(format!("{stem}_bev.png"));
    write_png(&path, &bird_eye_view(frame, &points, &view))
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Run `ringaug inspect`. Returns the number of errors reported (files or records).
pub fn run(args: &InspectArgs, settings: &Settings) -> anyhow::Result<usize> {
    let options = ReaderOptions {
        max_record_bytes: settings.decode.max_record_mib << 20,
        skip_corrupt: args.skip_corrupt || settings.decode.skip_corrupt,
    };
    if let Some(dir) = &args.png {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut summaries = Vec::new();
    let errors = crate::frames::each_frame(&crate::inputs::expand(&args.files)?, options, |file, frame| {
        let summary = FrameSummary::of(&frame)
            .with_context(|| format!("{}: frame {}", file.display(), frame.timestamp_micros))?;
        if !args.json {
            print!("{}", summary.to_text());
        }
        if let Some(dir) = &args.png {
            write_pngs(dir, &frame, settings)?;
        }
        summaries.push(summary);
        Ok(())
    })?;
    if args.json {
        #[derive(serde::Serialize)]
        struct Output<'a> {
            frames: &'a [FrameSummary],
        }
        println!("{}", serde_json::to_string_pretty(&Output { frames: &summaries })?);
    }
    Ok(errors)
}
