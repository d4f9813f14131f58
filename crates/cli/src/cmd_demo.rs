//! `ringaug demo`: the main job on the built-in default. Generates a synthetic segment on the
//! spot, inspects it (summary, camera montages, bird's-eye views), builds the scene and object
//! databases from it, and recomposes one training sample from them.

use crate::cmd_build::{self, BuildArgs, DbInfoArgs};
use crate::cmd_inspect::{self, InspectArgs};
use crate::cmd_sample::{self, SampleArgs};
use crate::cmd_synth::{self, SynthArgs};
use crate::settings::Settings;
use std::path::PathBuf;

/// Options of `ringaug demo`.
#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Output folder (segment, truth, and `inspect/` PNGs).
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    pub out: PathBuf,
    /// Frames to generate.
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Image scale.
    #[arg(long, default_value_t = 0.5)]
    pub scale: f64,
}

/// Run `ringaug demo`; returns the number of inputs that failed to inspect.
pub fn run(args: &DemoArgs, settings: &Settings) -> anyhow::Result<usize> {
    let synth = SynthArgs {
        out: args.out.clone(),
        frames: args.frames,
        seed: args.seed,
        scale: args.scale,
        no_truth: false,
        format: cmd_synth::Format::V1,
    };
    let tfrecord = cmd_synth::run(&synth)?;
    let png = args.out.join("inspect");
    let errors = cmd_inspect::run(
        &InspectArgs {
            files: vec![tfrecord.clone()],
            json: false,
            png: Some(png.clone()),
            skip_corrupt: false,
        },
        settings,
    )?;
    eprintln!("montages and bird's-eye views in {}", png.display());
    let db = args.out.join("db");
    let build = BuildArgs { inputs: vec![tfrecord], out: db.clone(), shard: None, jobs: None, sparse: false };
    let failed = cmd_build::run(&build, settings)?;
    cmd_build::run_info(&DbInfoArgs { db: db.clone(), json: false })?;
    let sample = SampleArgs {
        db,
        index: Some(0),
        clip: None,
        clip_len: None,
        epoch: 0,
        seed: args.seed,
        no_rig: false,
        cameras: None,
        png: Some(args.out.join("sample")),
        json: false,
        gpu: false,
        rows_of: None,
    };
    cmd_sample::run(&sample, settings)?;
    Ok(errors + failed)
}
