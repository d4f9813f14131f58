//! `ringaug bench`: where a user's time goes, on their own machine and data. Each figure is
//! measured `--rounds` times and printed as its fastest and median round, on one core (a pool of
//! one thread) and, where the stage runs in parallel, on all of them; the ratios are taken within
//! one run. Without `--db` a synthetic segment of the demo's shape is generated and built first.

use anyhow::Context;
use ringaug_decompose::Stages;
use ringaug_decompose::build::{NoProgress, build_segment};
use ringaug_export::{EpochsJob, Extras, Quiet, Stage, ViewOptions, export_split, rows_read, run_epochs};
use ringaug_recompose::{
    Database, Recomposer, RewarpParams, RgbdView, RigConfig, RigMotion, SampleKey, rewarp_ring,
};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::settings::Settings;

/// Options of `ringaug bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Database to measure (from `ringaug build`). Without it (and without `--segment`) a
    /// synthetic segment of the demo's shape is generated and built.
    #[arg(long, value_name = "DB")]
    pub db: Option<PathBuf>,
    /// A Waymo v1 segment whose build is measured (and, without `--db`, whose database the
    /// other figures use).
    #[arg(long, value_name = "FILE")]
    pub segment: Option<PathBuf>,
    /// Frames of the synthetic segment.
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    /// Rounds of each figure.
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// The first N frames of the database are the per-frame figures' scenes (re-render,
    /// insertion).
    #[arg(long, default_value_t = 4)]
    pub scenes: usize,
    /// Threads of the all-core figures (default: every core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Where the scratch files go (a fresh folder inside it, removed at the end).
    #[arg(long, value_name = "DIR")]
    pub work: Option<PathBuf>,
    /// Only these figures (comma-separated): build, epochs, rewarp, insertion, clip.
    #[arg(long, value_delimiter = ',', value_enum)]
    pub only: Vec<Part>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// A group of figures.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// `ringaug build` (needs a segment: `--segment`, or none of `--db`).
    Build,
    /// `ringaug epochs` and `ringaug export` of the same frames.
    Epochs,
    /// The rig re-render of whole rings.
    Rewarp,
    /// Insertion against plain loading.
    Insertion,
    /// A clip's frames (`[recompose.clip]`) against independent samples of the same frames.
    Clip,
}

/// One figure: its fastest and median round, per core and on all cores.
#[derive(Serialize, Debug)]
struct Figure {
    what: String,
    unit: &'static str,
    one_core: (f64, f64),
    all_cores: Option<(f64, f64)>,
}

#[derive(Serialize, Debug)]
struct Report {
    database: String,
    frames: usize,
    cameras: usize,
    threads: usize,
    rounds: usize,
    figures: Vec<Figure>,
    ratios: Vec<(String, f64)>,
}

/// A scratch folder removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(parent: Option<&Path>) -> anyhow::Result<Self> {
        let parent = parent.map_or_else(std::env::temp_dir, Path::to_path_buf);
        let dir = parent.join(format!("ringaug-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(Self(dir))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn pool(threads: usize) -> anyhow::Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().context("thread pool")
}

/// Fastest and median of `rounds` timings (s) of `f`.
fn timed(rounds: usize, mut f: impl FnMut(usize) -> anyhow::Result<()>) -> anyhow::Result<(f64, f64)> {
    let mut t = Vec::with_capacity(rounds);
    for k in 0..rounds {
        let start = Instant::now();
        f(k)?;
        t.push(start.elapsed().as_secs_f64());
    }
    Ok(fastest_median(t))
}

/// Fastest and median of timings (s); callers pass at least one (`--rounds` ≥ 1).
fn fastest_median(mut t: Vec<f64>) -> (f64, f64) {
    t.sort_by(f64::total_cmp);
    (t[0], t[t.len() / 2])
}

/// Milliseconds an item from the fastest and median time (s) of `items`.
fn ms_each(items: usize, (fast, median): (f64, f64)) -> (f64, f64) {
    (fast * 1e3 / items as f64, median * 1e3 / items as f64)
}

/// A figure measured on one thread alone.
fn one_core(what: &str, unit: &'static str, t: (f64, f64)) -> Figure {
    Figure { what: what.into(), unit, one_core: t, all_cores: None }
}

/// Items per second from the fastest and median time of `items`.
fn rate(items: usize, (fast, median): (f64, f64)) -> (f64, f64) {
    (items as f64 / fast, items as f64 / median)
}

/// Run `ringaug bench`.
pub fn run(args: &BenchArgs, settings: &Settings) -> anyhow::Result<()> {
    anyhow::ensure!(args.rounds >= 1, "--rounds must be at least 1");
    anyhow::ensure!(args.scenes >= 1, "--scenes must be at least 1");
    let threads = match args.jobs {
        Some(0) => anyhow::bail!("--jobs must be at least 1"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let wants = |p: Part| args.only.is_empty() || args.only.contains(&p);
    let scratch = Scratch::new(args.work.as_deref())?;
    let stages = Stages {
        build: settings.build.clone(),
        ground: settings.ground.clone(),
        freespace: settings.freespace.clone(),
    };
    let mut figures = Vec::new();
    let mut ratios = Vec::new();
    let segment = match (&args.segment, &args.db) {
        (Some(s), _) => Some(s.clone()),
        (None, Some(_)) => None,
        (None, None) => Some(synthetic_segment(&scratch.0, args.frames)?),
    };
    let mut built = None;
    if let Some(seg) = &segment {
        // Without --db the other figures need the database built here, once at least.
        let rounds = if wants(Part::Build) { args.rounds } else { 1 };
        let (figure, db) = bench_build(seg, &scratch.0, &stages, rounds, threads)?;
        if wants(Part::Build) {
            figures.push(figure);
        }
        built = Some(db);
    } else if args.only.contains(&Part::Build) {
        anyhow::bail!("--only build needs a segment to build: --segment FILE, or no --db");
    }
    let db_path = args.db.clone().or(built).context("no database to measure")?;
    let views = ViewOptions {
        size: settings.export.size.parse()?,
        jpeg_quality: settings.export.jpeg_quality,
        extras: Extras::default(),
    };
    let cfg = settings.recompose.clone();
    let recomposer = Recomposer::new(Database::open(&db_path)?, cfg.clone())?;
    let frames = recomposer.len();
    anyhow::ensure!(frames > 0, "{}: the database holds no frame", db_path.display());
    let cameras = recomposer.database().rig(0, cfg.camera_subset())?.len();
    if wants(Part::Epochs) {
        // As `ringaug epochs` runs it: the moved rigs re-rendered in the rows the views read.
        let reading = Recomposer::new(Database::open(&db_path)?, cfg.clone())?
            .with_rendered_rows(rows_read(views.size));
        let epochs = bench_epochs(&reading, &scratch.0, &views, args.rounds, threads, "")?;
        let every =
            bench_epochs(&recomposer, &scratch.0, &views, args.rounds, threads, ", every row re-rendered")?;
        ratios.push((
            "epochs, time a sample on one core: the rows read / every row re-rendered".into(),
            every.one_core.1 / epochs.one_core.1,
        ));
        let export = bench_export(recomposer.database(), &scratch.0, &views, &cfg, args.rounds)?;
        let ratio = export.one_core.1 / epochs.one_core.1;
        ratios.push(("epochs / export, time per frame on one core".into(), ratio));
        figures.push(epochs);
        figures.push(every);
        figures.push(export);
    }
    let scenes = args.scenes.min(frames);
    if wants(Part::Rewarp) {
        let (rotation, shift) = bench_rewarp(recomposer.database(), &cfg, scenes, args.rounds)?;
        figures.push(rotation);
        figures.push(shift);
    }
    if wants(Part::Insertion) {
        let (plain, inserted, cold) = bench_insertion(&db_path, &cfg, scenes, args.rounds)?;
        let ratio = inserted.one_core.1 / plain.one_core.1;
        ratios.push(("insertion / plain loading of the same scenes (models in memory)".into(), ratio));
        let ratio = cold.one_core.1 / plain.one_core.1;
        ratios.push(("insertion / plain loading, every model read from the database".into(), ratio));
        figures.push(plain);
        figures.push(inserted);
        figures.push(cold);
    }
    if wants(Part::Clip) && recomposer.clip_frames().is_empty() && args.only.is_empty() {
        eprintln!(
            "bench: no clip figures: no segment of the database holds {} frames (recompose.clip.len)",
            cfg.clip.len
        );
    } else if wants(Part::Clip) {
        let (clip, single) = bench_clip(&recomposer, scenes, args.rounds)?;
        ratios.push((
            "a clip's frame / an independent sample of the same frame".into(),
            clip.one_core.1 / single.one_core.1,
        ));
        figures.push(clip);
        figures.push(single);
    }
    let database = match (&args.db, &args.segment) {
        (Some(db), _) => db.display().to_string(),
        (None, Some(seg)) => format!("the database of {}, built here", seg.display()),
        (None, None) => format!("a synthetic {}-frame segment of the demo's shape, built here", args.frames),
    };
    let report = Report { database, frames, cameras, threads, rounds: args.rounds, figures, ratios };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", table(&report));
    }
    Ok(())
}

/// A segment of the demo's shape (`ringaug demo`: half-size images, no truth files).
fn synthetic_segment(dir: &Path, frames: usize) -> anyhow::Result<PathBuf> {
    anyhow::ensure!(frames >= 1, "--frames must be at least 1");
    let cfg = ringaug_synth::SynthConfig {
        frames,
        seed: 1,
        scale: 0.5,
        write_truth: false,
        ..ringaug_synth::SynthConfig::default()
    };
    eprintln!("bench: generating a synthetic segment of {frames} frames");
    Ok(ringaug_synth::generate_segment(&dir.join("synth"), &cfg)?.tfrecord)
}

/// `ringaug build` of `segment`, each round into a fresh database: frames/s on one thread and
/// on `threads`; the last database built on one thread is returned for the other figures.
fn bench_build(
    segment: &Path,
    dir: &Path,
    stages: &Stages,
    rounds: usize,
    threads: usize,
) -> anyhow::Result<(Figure, PathBuf)> {
    let mut frames = 0;
    let mut build = |name: String, threads: usize| -> anyhow::Result<PathBuf> {
        let db = dir.join(name);
        let _ = std::fs::remove_dir_all(&db);
        let entry = pool(threads)?.install(|| build_segment(segment, &db, stages, false, &NoProgress))?;
        frames = entry.frames;
        Ok(db)
    };
    eprintln!("bench: building {} ({rounds} rounds on 1 and {threads} threads)", segment.display());
    let one = timed(rounds, |k| build(format!("db-1-{k}"), 1).map(drop))?;
    let all = timed(rounds, |k| build(format!("db-n-{k}"), threads).map(drop))?;
    // The first round's database (each round writes its own folder).
    let kept = dir.join("db-1-0");
    let figure = Figure {
        what: format!("ringaug build ({frames} frames)"),
        unit: "frames/s",
        one_core: rate(frames, one),
        all_cores: Some(rate(frames, all)),
    };
    Ok((figure, kept))
}

/// `ringaug epochs` of one epoch, JPEGs and info parts written: samples/s.
fn bench_epochs(
    recomposer: &Recomposer,
    dir: &Path,
    views: &ViewOptions,
    rounds: usize,
    threads: usize,
    label: &str,
) -> anyhow::Result<Figure> {
    let n = recomposer.len();
    eprintln!("bench: ringaug epochs, {n} samples ({rounds} rounds on 1 and {threads} threads)");
    let epoch = |name: String, jobs: usize| -> anyhow::Result<()> {
        let out = dir.join(name);
        let _ = std::fs::remove_dir_all(&out);
        let job = EpochsJob {
            out: out.clone(),
            epochs: 1,
            seed: 0,
            shard: ringaug_core::Shard::ALL,
            jobs,
            stage: Stage::Full,
            views: *views,
            clips: false,
        };
        run_epochs(recomposer, &job, &Quiet)?;
        let _ = std::fs::remove_dir_all(&out);
        Ok(())
    };
    let one = timed(rounds, |k| epoch(format!("epochs-1-{k}"), 1))?;
    let all = timed(rounds, |k| epoch(format!("epochs-n-{k}"), threads))?;
    Ok(Figure {
        what: format!("ringaug epochs ({n} samples, {}){label}", views.size),
        unit: "samples/s",
        one_core: rate(n, one),
        all_cores: Some(rate(n, all)),
    })
}

/// `ringaug export` of the same frames (no augmentation) on one thread: frames/s.
fn bench_export(
    db: &Database,
    dir: &Path,
    views: &ViewOptions,
    cfg: &ringaug_recompose::RecomposeConfig,
    rounds: usize,
) -> anyhow::Result<Figure> {
    let n = db.frames().len();
    let one = timed(rounds, |k| {
        let out = dir.join(format!("export-{k}"));
        let _ = std::fs::remove_dir_all(&out);
        export_split(db, &out, "val", views, cfg.camera_subset(), 1)?;
        let _ = std::fs::remove_dir_all(&out);
        Ok(())
    })?;
    Ok(one_core(&format!("ringaug export, the same frames un-augmented ({n})"), "frames/s", rate(n, one)))
}

/// The rig re-render of whole rings of the first `scenes` raw scenes, on one thread, for a
/// rotation (pitch 1°, roll −1°) and a motion with a shift (the same and 1 m forward): ms a ring.
fn bench_rewarp(
    db: &Database,
    cfg: &ringaug_recompose::RecomposeConfig,
    scenes: usize,
    rounds: usize,
) -> anyhow::Result<(Figure, Figure)> {
    let loaded = (0..scenes)
        .map(|i| db.load_scene_of(i, false, cfg.camera_subset()))
        .collect::<Result<Vec<_>, _>>()?;
    let rotation = RigMotion { pitch_deg: 1.0, roll_deg: -1.0, ..RigMotion::default() };
    let shift = RigMotion { forward_m: 1.0, ..rotation };
    let p = RewarpParams::default();
    let one = pool(1)?;
    let ring = |m: &RigMotion| {
        timed(rounds, |_| {
            for s in &loaded {
                let views: Vec<RgbdView> = s.cameras.iter().map(|c| c.view()).collect();
                one.install(|| rewarp_ring(&views, m, &s.ground, &p))?;
            }
            Ok(())
        })
    };
    eprintln!("bench: rig re-render of {scenes} rings ({rounds} rounds on 1 thread)");
    let (r, s) = (ms_each(scenes, ring(&rotation)?), ms_each(scenes, ring(&shift)?));
    Ok((
        one_core("rig re-render, rotation (pitch 1°, roll −1°)", "ms a ring", r),
        one_core("rig re-render, rotation and 1 m forward", "ms a ring", s),
    ))
}

/// A sample with the default insertion and no rig motion, against plain loading of the same
/// scene (raw or empty as the key draws it), on one thread: ms a sample.
fn bench_insertion(
    db_path: &Path,
    cfg: &ringaug_recompose::RecomposeConfig,
    scenes: usize,
    rounds: usize,
) -> anyhow::Result<(Figure, Figure, Figure)> {
    let cfg = ringaug_recompose::RecomposeConfig { rig: RigConfig::off(), ..cfg.clone() };
    let recomposer = Recomposer::new(Database::open(db_path)?, cfg.clone())?;
    let keys: Vec<SampleKey> = (0..scenes as u64).map(|i| SampleKey::new(0, 0, i)).collect();
    let one = pool(1)?;
    eprintln!("bench: insertion into {scenes} scenes ({rounds} rounds on 1 thread)");
    let plain = timed(rounds, |_| {
        for k in &keys {
            let empty = recomposer.is_empty_scene(k);
            one.install(|| {
                recomposer.database().load_scene_of(k.index as usize, empty, cfg.camera_subset())
            })?;
        }
        Ok(())
    })?;
    let inserted = timed(rounds, |_| {
        for k in &keys {
            one.install(|| recomposer.sample(*k))?;
        }
        Ok(())
    })?;
    let (held, bytes) = recomposer.database().models_held();
    eprintln!(
        "bench: {held} object models in memory after these samples, {:.1} MiB",
        bytes as f64 / f64::from(1 << 20)
    );
    // A database of real size holds far more objects than a worker meets twice: each sample
    // here opens the database anew (untimed), so that every object model it tries is read and
    // prepared on the spot, as most are in a worker over a large database.
    let mut cold = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let mut t = 0.0;
        for k in &keys {
            let fresh = Recomposer::new(Database::open(db_path)?, cfg.clone())?;
            let start = Instant::now();
            one.install(|| fresh.sample(*k))?;
            t += start.elapsed().as_secs_f64();
        }
        cold.push(t);
    }
    Ok((
        one_core("plain loading of a scene", "ms a sample", ms_each(scenes, plain)),
        one_core(
            "a sample with objects inserted, no rig motion (models already in memory)",
            "ms a sample",
            ms_each(scenes, inserted),
        ),
        one_core(
            "the same, every object model read from the database",
            "ms a sample",
            ms_each(scenes, fastest_median(cold)),
        ),
    ))
}

/// Up to `clips` clips of the settings' `[recompose.clip]`, against independent samples of the
/// same frames (same settings, rig perturbation included), on one thread: ms a frame.
fn bench_clip(recomposer: &Recomposer, clips: usize, rounds: usize) -> anyhow::Result<(Figure, Figure)> {
    let all = recomposer.clip_frames();
    anyhow::ensure!(
        !all.is_empty(),
        "no segment of the database holds a clip of {} frames (recompose.clip.len)",
        recomposer.config().clip.len
    );
    let chosen: Vec<(u64, &Vec<usize>)> =
        all.iter().take(clips).enumerate().map(|(c, f)| (c as u64, f)).collect();
    let frames: usize = chosen.iter().map(|(_, f)| f.len()).sum();
    let one = pool(1)?;
    eprintln!(
        "bench: {} clips of {} frames ({rounds} rounds on 1 thread)",
        chosen.len(),
        recomposer.config().clip.len
    );
    let clip = timed(rounds, |_| {
        for (c, _) in &chosen {
            one.install(|| recomposer.clip(ringaug_recompose::ClipKey::new(0, 0, *c)))?;
        }
        Ok(())
    })?;
    let single = timed(rounds, |_| {
        for (_, f) in &chosen {
            for &i in *f {
                one.install(|| recomposer.sample(SampleKey::new(0, 0, i as u64)))?;
            }
        }
        Ok(())
    })?;
    Ok((
        one_core("a frame of a clip", "ms a frame", ms_each(frames, clip)),
        one_core("an independent sample of the same frame", "ms a frame", ms_each(frames, single)),
    ))
}

fn table(r: &Report) -> String {
    let mut s = format!(
        "ringaug bench: {} ({} frames, {} cameras), {} rounds, all cores = {} threads\n\n",
        r.database, r.frames, r.cameras, r.rounds, r.threads
    );
    s.push_str(&format!(
        "{:<58} {:>28} {:>28}\n",
        "figure", "one core: fastest · median", "all cores: fastest · median"
    ));
    for f in &r.figures {
        let pair = |(a, b): (f64, f64)| format!("{a:.2} · {b:.2} {}", f.unit);
        let all = f.all_cores.map_or_else(|| "–".to_string(), pair);
        s.push_str(&format!("{:<58} {:>28} {:>28}\n", f.what, pair(f.one_core), all));
    }
    s.push('\n');
    for (what, v) in &r.ratios {
        s.push_str(&format!("{what}: {v:.2}×\n"));
    }
    s
}
