//! `ringaug epochs`, `ringaug export`, `ringaug export-preds`: what mmdet3d's PETR trains on,
//! is validated on, and what `ringaug eval` scores.

use crate::settings::Settings;
use anyhow::{Context as _, bail};
use ringaug_export::nuscenes::{PICKLE_READER_PY, convert_predictions};
use ringaug_export::{EpochsJob, Extras, Shard, Size, Stage, ViewOptions};
use ringaug_recompose::{Database, Recomposer};
use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Optional layers beside the JPEGs.
#[derive(clap::Args, Debug, Clone)]
pub struct LayerArgs {
    /// Also write per view its depth (16-bit PNG, m × 256).
    #[arg(long)]
    pub depth: bool,
    /// Also write per view its observed mask (8-bit PNG, 255 = explained by a source pixel).
    #[arg(long)]
    pub observed: bool,
    /// Also write per view its object ids (16-bit PNG, 1 + the index into `instances`).
    #[arg(long)]
    pub ids: bool,
    /// Size of every view, HxW, multiples of 32 (default: `[export] size`).
    #[arg(long, value_name = "HxW")]
    pub size: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// The views' cameras, comma-separated (e.g. FRONT: the paper's Waymo-Mono setting);
    /// default `[recompose] cameras`, all five.
    #[arg(long, value_name = "NAMES")]
    pub cameras: Option<String>,
}

impl LayerArgs {
    fn views(&self, settings: &Settings) -> anyhow::Result<ViewOptions> {
        let size: Size = self.size.as_deref().unwrap_or(&settings.export.size).parse()?;
        Ok(ViewOptions {
            size,
            jpeg_quality: settings.export.jpeg_quality,
            extras: Extras { depth: self.depth, observed: self.observed, ids: self.ids },
        })
    }

    fn jobs(&self) -> anyhow::Result<usize> {
        match self.jobs {
            Some(0) => bail!("--jobs must be at least 1"),
            Some(n) => Ok(n),
            None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
        }
    }
}

/// Options of `ringaug epochs`.
#[derive(clap::Args, Debug)]
pub struct EpochsArgs {
    /// Database folder (from `ringaug build`).
    #[arg(long, value_name = "DB", required_unless_present = "merge")]
    pub db: Option<PathBuf>,
    /// Output folder (resumed if it holds this run already).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Epochs.
    #[arg(long, default_value_t = 1)]
    pub epochs: u64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// This process's part, I/N: the samples whose position (epoch · N_samples + index) is I mod N.
    #[arg(long, value_name = "I/N", default_value = "0/1")]
    pub shard: String,
    /// Supervision stage: full (every label), pretrain (empty scenes, sparse_keep objects),
    /// finetune (raw scenes of fully annotated segments, empty scenes of all, the annotated objects).
    #[arg(long, value_enum, default_value_t = StageArg::Full)]
    pub stage: StageArg,
    /// Only assemble the info files of a folder whose shards have all finished.
    #[arg(long)]
    pub merge: bool,
    /// Write clips of L consecutive frames for temporal detectors (StreamPETR, PETRv2): each
    /// clip's objects placed once in the world, one rig motion per clip, infos with `prev`/`next`,
    /// `scene_token`, `ego2global`, instance ids and velocities (stride and motion settings:
    /// `[recompose.clip]`).
    #[arg(long, value_name = "L")]
    pub clip_len: Option<usize>,
    #[command(flatten)]
    pub layers: LayerArgs,
}

/// `--stage`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum StageArg {
    /// Every label.
    Full,
    /// Sparse pre-training.
    Pretrain,
    /// Fine-tuning.
    Finetune,
}

/// Run `ringaug epochs`.
pub fn run_epochs(args: &EpochsArgs, settings: &Settings) -> anyhow::Result<()> {
    if args.merge {
        let s = ringaug_export::merge(&args.out)?;
        eprintln!(
            "assembled {}: {} epochs, {:?} samples each, {} without labels left out",
            args.out.join("infos").display(),
            s.samples_per_epoch.len(),
            s.samples_per_epoch,
            s.dropped_without_labels
        );
        return Ok(());
    }
    let db_path = args.db.as_ref().context("--db is required")?;
    let db = Database::open(db_path)?;
    let stage = match args.stage {
        StageArg::Full => Stage::Full,
        StageArg::Pretrain => Stage::Pretrain,
        StageArg::Finetune => Stage::Finetune,
    };
    let mut cfg = crate::settings::with_cameras(&settings.recompose, args.layers.cameras.as_deref())?;
    stage.apply(&mut cfg, db.manifest().sparse)?;
    if let Some(len) = args.clip_len {
        cfg.clip.len = len;
    }
    let views = args.layers.views(settings)?;
    let recomposer = Recomposer::new(db, cfg)?.with_rendered_rows(ringaug_export::rows_read(views.size));
    let shard: Shard = args.shard.parse()?;
    let job = EpochsJob {
        out: args.out.clone(),
        epochs: args.epochs,
        seed: args.seed,
        shard,
        jobs: args.layers.jobs()?,
        stage,
        views,
        clips: args.clip_len.is_some(),
    };
    let bar = Bar::new("epochs");
    let report = ringaug_export::run_epochs(&recomposer, &job, &bar)?;
    bar.finish();
    eprintln!(
        "shard {}/{}: {} samples ({} written now, {} finished before) in {}",
        shard.index,
        shard.count,
        report.shard_samples,
        report.written,
        report.resumed,
        args.out.display()
    );
    match report.assembled {
        Some(s) => eprintln!(
            "info files in {}: {} epochs, {:?} samples each ({} labels; {} samples without labels left out)",
            args.out.join("infos").display(),
            s.samples_per_epoch.len(),
            s.samples_per_epoch,
            s.instances,
            s.dropped_without_labels
        ),
        None => eprintln!(
            "other shards are not finished; when they are, run `ringaug epochs --merge --out {}`",
            args.out.display()
        ),
    }
    Ok(())
}

/// Options of `ringaug export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Database folder (from `ringaug build`).
    #[arg(long, value_name = "DB")]
    pub db: PathBuf,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Split name (the info file is `DIR/infos/SPLIT.json`).
    #[arg(long, default_value = "val")]
    pub split: String,
    #[command(flatten)]
    pub layers: LayerArgs,
}

/// Run `ringaug export`.
pub fn run_export(args: &ExportArgs, settings: &Settings) -> anyhow::Result<()> {
    let db = Database::open(&args.db)?;
    let views = args.layers.views(settings)?;
    let cfg = crate::settings::with_cameras(&settings.recompose, args.layers.cameras.as_deref())?;
    let r = ringaug_export::export_split(
        &db,
        &args.out,
        &args.split,
        &views,
        cfg.camera_subset(),
        args.layers.jobs()?,
    )?;
    eprintln!(
        "{} frames, {} labels in {}, {} ground-truth boxes in {} (score with `ringaug eval --gt {} --rig {}`)",
        r.frames,
        r.instances,
        args.out.join(format!("infos/{}.json", args.split)).display(),
        r.gt_boxes,
        args.out.join("gt_nuscenes.json").display(),
        args.out.join("gt_nuscenes.json").display(),
        args.out.join("rig.json").display(),
    );
    Ok(())
}

/// Options of `ringaug export-preds`.
#[derive(clap::Args, Debug)]
pub struct ExportPredsArgs {
    /// The info file the predictions were made on (`ringaug export`'s `infos/SPLIT.json`).
    #[arg(long, value_name = "INFO")]
    pub infos: PathBuf,
    /// mmdet3d predictions: mmengine's `DumpResults` pickle (`.pkl`; read with the Python of
    /// `$RINGAUG_PYTHON`, or `python3`, which must import torch and mmdet3d), or its JSON form.
    #[arg(long, value_name = "RESULTS")]
    pub pred: PathBuf,
    /// nuScenes results file to write.
    #[arg(long, value_name = "PRED.json")]
    pub out: PathBuf,
    /// The model's class order (the config's `metainfo.classes`).
    #[arg(long, default_value = "Car,Pedestrian,Cyclist")]
    pub classes: String,
}

/// Run `ringaug export-preds`.
pub fn run_export_preds(args: &ExportPredsArgs) -> anyhow::Result<()> {
    let infos: ringaug_export::infos::InfoFile = serde_json::from_slice(
        &std::fs::read(&args.infos).with_context(|| format!("reading {}", args.infos.display()))?,
    )
    .with_context(|| format!("{}: not an info file", args.infos.display()))?;
    let dump = if args.pred.extension().is_some_and(|e| e == "pkl" || e == "pickle") {
        read_pickle(&args.pred)?
    } else {
        std::fs::read_to_string(&args.pred).with_context(|| format!("reading {}", args.pred.display()))?
    };
    let classes: Vec<String> = args.classes.split(',').map(|c| c.trim().to_string()).collect();
    let (doc, stats) = convert_predictions(&infos, &dump, &args.pred, &classes)?;
    let bytes = serde_json::to_vec(&doc)?;
    ringaug_decode::encode::write_atomic(&args.out, &bytes)
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "{} boxes of {} results over {} frames ({} frames without a result, {} boxes beyond 500 dropped) in {}",
        stats.boxes,
        stats.results,
        stats.frames,
        stats.frames_without_result,
        stats.truncated,
        args.out.display()
    );
    Ok(())
}

/// The JSON form of a `DumpResults` pickle, by the embedded reader.
fn read_pickle(path: &std::path::Path) -> anyhow::Result<String> {
    let python = std::env::var("RINGAUG_PYTHON").unwrap_or_else(|_| "python3".into());
    let out = std::process::Command::new(&python)
        .arg("-c")
        .arg(PICKLE_READER_PY)
        .arg(path)
        .output()
        .with_context(|| format!("running {python} to read {} (set RINGAUG_PYTHON)", path.display()))?;
    if !out.status.success() {
        bail!(
            "{}: {python} could not read the pickle (it needs torch and mmdet3d; set RINGAUG_PYTHON to the training environment's python): {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    String::from_utf8(out.stdout).with_context(|| format!("{}: reader output is not UTF-8", path.display()))
}

/// A progress line on stderr with rate and ETA: redrawn in place on a terminal, a line every
/// 10 s otherwise.
struct Bar {
    what: &'static str,
    total: AtomicUsize,
    done: AtomicUsize,
    start: Mutex<(Instant, usize)>,
    last: Mutex<Instant>,
    tty: bool,
}

impl Bar {
    fn new(what: &'static str) -> Self {
        let now = Instant::now();
        Self {
            what,
            total: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            start: Mutex::new((now, 0)),
            last: Mutex::new(now),
            tty: std::io::stderr().is_terminal(),
        }
    }

    fn draw(&self, force: bool) {
        let Ok(mut last) = self.last.lock() else { return };
        let every = if self.tty { Duration::from_millis(200) } else { Duration::from_secs(10) };
        if !force && last.elapsed() < every {
            return;
        }
        *last = Instant::now();
        let (t0, done0) = self.start.lock().map(|s| *s).unwrap_or((Instant::now(), 0));
        let (done, total) = (self.done.load(Ordering::Relaxed), self.total.load(Ordering::Relaxed));
        let secs = t0.elapsed().as_secs_f64().max(1e-3);
        let rate = (done - done0) as f64 / secs;
        let eta = if rate > 0.0 { format!("{:.0} s", (total - done) as f64 / rate) } else { "?".into() };
        let line = format!("{}: {done}/{total} samples, {rate:.2}/s, ETA {eta}", self.what);
        if self.tty {
            eprint!("\r{line}   ");
        } else {
            eprintln!("{line}");
        }
    }

    fn finish(&self) {
        self.draw(true);
        if self.tty {
            eprintln!();
        }
    }
}

impl ringaug_export::Progress for Bar {
    fn start(&self, total: usize, done: usize) {
        self.total.store(total, Ordering::Relaxed);
        self.done.store(done, Ordering::Relaxed);
        if let Ok(mut s) = self.start.lock() {
            *s = (Instant::now(), done);
        }
    }

    fn advance(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
        self.draw(false);
    }
}
