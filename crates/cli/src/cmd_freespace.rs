//! `ringaug freespace`: per frame, fit the ground, build the 360° freespace map and write its
//! colour view `<segment>_<timestamp>_freespace.png` (and, with `--store`, the stored 8-bit form
//! `<segment>_<timestamp>_freespace_states.png`).

use anyhow::Context as _;
use ringaug_decode::{PointColumns, ReaderOptions, RingFrame, point_positions};
use ringaug_freespace::{
    BuilderCache, CellState, FreespaceConfig, GroundConfig, fit_ground, movable_boxes, render_png_bytes,
};
use ringaug_geometry::WaymoCameraModel;
use std::path::{Path, PathBuf};

/// Options of `ringaug freespace`.
#[derive(clap::Args, Debug)]
pub struct FreespaceArgs {
    /// Waymo v1 segment files (`.tfrecord`).
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Write the colour views here (created if missing).
    #[arg(long, value_name = "DIR", required = true)]
    pub png: PathBuf,
    /// Also write the stored form (8-bit grey, values 0–3) beside each view.
    #[arg(long)]
    pub store: bool,
    /// Report corrupt records and continue.
    #[arg(long)]
    pub skip_corrupt: bool,
}

fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    ringaug_decode::encode::write_atomic(path, bytes).with_context(|| format!("writing {}", path.display()))
}

fn cameras(frame: &RingFrame) -> Vec<WaymoCameraModel> {
    frame.cameras.values().map(|c| c.model).collect()
}

/// One frame: returns a one-line summary.
fn one_frame(
    frame: &RingFrame,
    builders: &mut BuilderCache,
    args: &FreespaceArgs,
    cfg: &FreespaceConfig,
    ground_cfg: &GroundConfig,
) -> anyhow::Result<String> {
    let stem = format!("{}_{}", frame.segment, frame.timestamp_micros);
    let points =
        PointColumns::from_positions(&point_positions(frame).with_context(|| format!("LiDAR of {stem}"))?);
    let labels: Vec<_> = frame.labels.iter().map(|l| l.box3).collect();
    let ground = fit_ground(&points, &labels, ground_cfg);
    let rig = cameras(frame);
    let b = builders.get(cfg, &rig).context("freespace settings")?;
    let movable = movable_boxes(&frame.labels);
    let map = b.build(&points, &ground, &movable);
    let png = render_png_bytes(&map, &movable).with_context(|| format!("encoding the view of {stem}"))?;
    write_atomic(&args.png.join(format!("{stem}_freespace.png")), &png)?;
    if args.store {
        let bytes = map.to_png_bytes().with_context(|| format!("encoding the map of {stem}"))?;
        write_atomic(&args.png.join(format!("{stem}_freespace_states.png")), &bytes)?;
    }
    Ok(format!(
        "{stem}: {} points, ground [{:.4}, {:.4}, {:.4}, {:.3}]{} ({} inliers), valid {} cells, invalid {}, \
         not visible {}",
        points.len(),
        ground.a,
        ground.b,
        ground.c,
        ground.d,
        if ground.fallback { " FALLBACK" } else { "" },
        ground.inliers,
        map.count(CellState::Valid),
        map.count(CellState::Invalid),
        map.count(CellState::HiddenFree) + map.count(CellState::HiddenInvalid),
    ))
}

/// Run `ringaug freespace` with the resolved `[freespace]` and `[ground]` settings; returns the
/// number of bad inputs.
pub fn run(args: &FreespaceArgs, cfg: &FreespaceConfig, ground_cfg: &GroundConfig) -> anyhow::Result<usize> {
    cfg.validate().context("[freespace] settings")?;
    ground_cfg.validate().context("[ground] settings")?;
    std::fs::create_dir_all(&args.png).with_context(|| format!("creating {}", args.png.display()))?;
    let options = ReaderOptions { skip_corrupt: args.skip_corrupt, ..ReaderOptions::default() };
    let mut builders = BuilderCache::default();
    let mut failed = 0usize;
    let bad = crate::frames::each_frame(&args.files, options, |file, frame| {
        match one_frame(&frame, &mut builders, args, cfg, ground_cfg) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("error: {}: {e:#}", file.display());
                failed += 1;
            }
        }
        Ok(())
    })?;
    Ok(bad + failed)
}
