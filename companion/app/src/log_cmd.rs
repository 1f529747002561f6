//! `companion log summary FILE`: counts, duration, rates and gaps per channel of an MCAP flight log.
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[derive(Args)]
pub struct LogArgs {
    #[command(subcommand)]
    cmd: LogCmd,
}

#[derive(Subcommand)]
enum LogCmd {
    /// Per-channel message counts, rates and largest gaps; says whether the file was finalised.
    Summary {
        file: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(a: LogArgs) -> Result<()> {
    match a.cmd {
        LogCmd::Summary { file, json } => {
            let bytes = std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let s = fafp_runtime::log_summary::summarize(&bytes).with_context(|| format!("summarising {}", file.display()))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                print!("{s}");
            }
            Ok(())
        }
    }
}
