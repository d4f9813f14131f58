//! The `ringaug` command line. Thin: parse arguments, resolve settings once, call a stage crate,
//! map the outcome to an exit code (0 success, 1 some inputs failed, 2 the command failed).

mod cmd_bench;
mod cmd_build;
mod cmd_convert;
mod cmd_demo;
mod cmd_eval;
mod cmd_export;
mod cmd_freespace;
mod cmd_inspect;
mod cmd_sample;
mod cmd_synth;
mod frames;
mod inputs;
mod settings;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// ringaug: object-scene-camera decomposition and recomposition for Waymo's five-camera ring.
#[derive(Parser, Debug)]
#[command(name = "ringaug", version, about)]
struct Cli {
    /// Settings file (TOML) overriding `configs/default.toml`.
    #[arg(long, global = true, value_name = "FILE")]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The main job on the built-in default: generate a synthetic segment and inspect it.
    Demo(cmd_demo::DemoArgs),
    /// Summarise Waymo segments (v1 files or v2 roots); optionally draw camera montages and
    /// bird's-eye views.
    Inspect(cmd_inspect::InspectArgs),
    /// Write a synthetic Waymo-format segment (v1 TFRecord or v2 Parquet) and its ground truth.
    Synth(cmd_synth::SynthArgs),
    /// Write Waymo v1 segments as a v2 dataset root (Parquet components).
    Convert(cmd_convert::ConvertArgs),
    /// Decompose segments into the scene database and the object database.
    Build(cmd_build::BuildArgs),
    /// Inspect a database.
    #[command(subcommand)]
    Db(DbCommand),
    /// Recompose one training sample: a scene with objects inserted into all five cameras.
    Sample(cmd_sample::SampleArgs),
    /// Draw freespace maps (valid, invalid, not visible, boxes) of segments' frames.
    Freespace(cmd_freespace::FreespaceArgs),
    /// Pre-cache E epochs of recomposed samples for mmdet3d's PETR (JPEGs and info files).
    Epochs(cmd_export::EpochsArgs),
    /// Export the un-augmented frames (validation set), their NDS* ground truth and camera rig.
    Export(cmd_export::ExportArgs),
    /// Convert mmdet3d predictions (DumpResults pickle or JSON) to the nuScenes results format.
    ExportPreds(cmd_export::ExportPredsArgs),
    /// NDS* of predictions against ground truth (nuScenes detection results format).
    Eval(cmd_eval::EvalArgs),
    /// Where the time goes on this machine and data: build, epochs, export, the rig re-render
    /// and insertion, on one core and on all of them.
    Bench(cmd_bench::BenchArgs),
}

#[derive(Subcommand, Debug)]
enum DbCommand {
    /// Segments, frames, objects, bytes, freespace maps of a database.
    Info(cmd_build::DbInfoArgs),
}

fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    let settings = settings::Settings::resolve(cli.config.as_deref())?;
    match &cli.command {
        Command::Inspect(args) => {
            let errors = cmd_inspect::run(args, &settings)?;
            Ok(if errors == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Demo(args) => {
            let errors = cmd_demo::run(args, &settings)?;
            Ok(if errors == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Synth(args) => {
            cmd_synth::run(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Convert(args) => {
            let failed = cmd_convert::run(args)?;
            Ok(if failed == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Build(args) => {
            let failed = cmd_build::run(args, &settings)?;
            Ok(if failed == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Db(DbCommand::Info(args)) => {
            cmd_build::run_info(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Sample(args) => {
            cmd_sample::run(args, &settings)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Freespace(args) => {
            let errors = cmd_freespace::run(args, &settings.freespace, &settings.ground)?;
            Ok(if errors == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Epochs(args) => {
            cmd_export::run_epochs(args, &settings)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Export(args) => {
            cmd_export::run_export(args, &settings)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::ExportPreds(args) => {
            cmd_export::run_export_preds(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Eval(args) => {
            cmd_eval::run(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(args) => {
            cmd_bench::run(args, &settings)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn main() -> ExitCode {
    if let Some(missing) = missing_cpu_features() {
        eprintln!(
            "error: this build of ringaug targets x86-64-v3, and this CPU lacks {missing}; rebuild \
             without the `target-cpu` line of .cargo/config.toml (README, design notes)"
        );
        return ExitCode::from(2);
    }
    let cli = Cli::parse();
    match run(&cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", report(&e));
            ExitCode::from(2)
        }
    }
}

/// The first CPU feature that the build was compiled for and this CPU lacks (`.cargo/config.toml`
/// builds for x86-64-v3), checked before anything else runs.
fn missing_cpu_features() -> Option<&'static str> {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        let wanted = [
            ("avx2", std::arch::is_x86_feature_detected!("avx2")),
            ("fma", std::arch::is_x86_feature_detected!("fma")),
            ("bmi2", std::arch::is_x86_feature_detected!("bmi2")),
        ];
        if let Some((name, _)) = wanted.iter().find(|(_, has)| !has) {
            return Some(name);
        }
    }
    None
}

/// The error and its causes, each once: a cause whose text its parent already holds (typed
/// errors that print their source) is not repeated.
fn report(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if out.contains(&s) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&s);
    }
    out
}
