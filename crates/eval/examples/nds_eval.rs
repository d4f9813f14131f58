//! `ringaug eval` without the CLI crate: the very same `cmd_eval.rs`, compiled here so that the
//! eval crate can be checked (and `tools/nds_check.py` run) on its own.
//!
//! ```text
//! cargo run --release -p ringaug-eval --example nds_eval -- --gt GT.json --pred PRED.json --json
//! ```

#[path = "../../cli/src/cmd_eval.rs"]
mod cmd_eval;

use clap::Parser;

/// `ringaug eval`, standalone.
#[derive(Parser, Debug)]
#[command(name = "nds_eval", about = "NDS* exactly as the nuScenes devkit computes its terms")]
struct Cli {
    #[command(flatten)]
    args: cmd_eval::EvalArgs,
}

fn main() -> anyhow::Result<()> {
    cmd_eval::run(&Cli::parse().args)
}
