//! `ringaug freespace`: per frame, fit the ground, build the 360° freespace map (from its own
//! LiDAR and the static returns of the frames around it) and write its colour view `<segment>_<timestamp>_freespace.png` (and, with `--store`, the stored 8-bit form
//! `<segment>_<timestamp>_freespace_states.png`).

use anyhow::Context as _;
use ringaug_decode::{PointColumns, ReaderOptions, RingFrame, point_positions};
use ringaug_freespace::{
    BuilderCache, CellState, FrameInput, FreespaceBuilder, FreespaceConfig, GroundConfig, HistoryRule,
    HistoryWindow, ReadyFrame, StaticEvidence, fit_ground, render_png_bytes,
};
use ringaug_geometry::WaymoCameraModel;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Options of `ringaug freespace`.
#[derive(clap::Args, Debug)]
pub struct FreespaceArgs {
    /// Waymo segments: v1 files (`.tfrecord`), folders of them, or v2 dataset roots
    /// (`<root>/<component>/<segment>.parquet`).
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

/// A frame waiting for the frames after it (the evidence of its map).
struct Waiting {
    file: PathBuf,
    stem: String,
    points: usize,
    builder: Arc<FreespaceBuilder>,
}

/// One frame's inputs: its own returns, ground and boxes, its evidence for its neighbours.
fn prepare(
    file: &Path,
    frame: &RingFrame,
    builders: &mut BuilderCache,
    cfg: &FreespaceConfig,
    ground_cfg: &GroundConfig,
) -> anyhow::Result<(FrameInput, StaticEvidence, Waiting)> {
    let stem = format!("{}_{}", frame.segment, frame.timestamp_micros);
    let points =
        PointColumns::from_positions(&point_positions(frame).with_context(|| format!("LiDAR of {stem}"))?);
    let labels: Vec<_> = frame.labels.iter().map(|l| l.box3).collect();
    let ground = fit_ground(&points, &labels, ground_cfg);
    let builder = builders.get(cfg, &cameras(frame)).context("freespace settings")?;
    let (input, evidence) = FrameInput::new(
        &builder,
        frame.timestamp_micros,
        frame.global_from_vehicle,
        &points,
        ground,
        ringaug_decode::movable_boxes(&frame.labels),
    );
    Ok((input, evidence, Waiting { file: file.to_path_buf(), stem, points: points.len(), builder }))
}

/// A frame whose evidence is complete: build and write its map; returns a one-line summary.
fn write_map(ready: &ReadyFrame<Waiting>, args: &FreespaceArgs) -> anyhow::Result<String> {
    let Waiting { stem, points, builder, .. } = &ready.payload;
    let (ground, movable) = (&ready.frame.ground, &ready.frame.movable);
    let map = ready.build(builder);
    let png = render_png_bytes(&map, movable).with_context(|| format!("encoding the view of {stem}"))?;
    write_atomic(&args.png.join(format!("{stem}_freespace.png")), &png)?;
    if args.store {
        let bytes = map.to_png_bytes().with_context(|| format!("encoding the map of {stem}"))?;
        write_atomic(&args.png.join(format!("{stem}_freespace_states.png")), &bytes)?;
    }
    Ok(format!(
        "{stem}: {points} points (+{} static returns of {} other frames), ground [{:.4}, {:.4}, {:.4}, {:.3}]{} \
         ({} inliers), valid {} cells, invalid {}, not visible {}",
        ready.borrowed_points(),
        ready.history.len(),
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

/// Write the maps of `ready`; returns how many failed.
fn write_maps(ready: Vec<ReadyFrame<Waiting>>, args: &FreespaceArgs) -> usize {
    let mut failed = 0;
    for r in ready {
        match write_map(&r, args) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("error: {}: {e:#}", r.payload.file.display());
                failed += 1;
            }
        }
    }
    failed
}

/// Run `ringaug freespace` with the resolved `[freespace]` and `[ground]` settings; returns the
/// number of bad inputs. A frame's map also takes the static returns of the frames around it in
/// its segment (`history_*` settings), so maps are written as soon as those frames are read.
pub fn run(args: &FreespaceArgs, cfg: &FreespaceConfig, ground_cfg: &GroundConfig) -> anyhow::Result<usize> {
    cfg.validate().context("[freespace] settings")?;
    ground_cfg.validate().context("[ground] settings")?;
    std::fs::create_dir_all(&args.png).with_context(|| format!("creating {}", args.png.display()))?;
    let options = ReaderOptions { skip_corrupt: args.skip_corrupt, ..ReaderOptions::default() };
    let mut builders = BuilderCache::default();
    let mut failed = 0usize;
    // The segment being read and its window.
    let mut window: Option<(String, HistoryWindow<Waiting>)> = None;
    let bad = crate::frames::each_frame(&crate::inputs::expand(&args.files)?, options, |file, frame| {
        if window.as_ref().is_some_and(|(segment, _)| *segment != frame.segment)
            && let Some((_, w)) = window.take()
        {
            failed += write_maps(w.finish(), args);
        }
        match prepare(file, &frame, &mut builders, cfg, ground_cfg) {
            Ok((input, evidence, waiting)) => {
                let (_, w) = window
                    .get_or_insert_with(|| (frame.segment.clone(), HistoryWindow::new(HistoryRule::of(cfg))));
                failed += write_maps(w.push(input, evidence, waiting), args);
            }
            Err(e) => {
                eprintln!("error: {}: {e:#}", file.display());
                failed += 1;
            }
        }
        Ok(())
    })?;
    if let Some((_, w)) = window {
        failed += write_maps(w.finish(), args);
    }
    Ok(bad + failed)
}
