//! `companion log summary FILE`: counts, duration, rates and gaps per channel of an MCAP flight log;
//! `companion log replay FILE`: the flight's replans again, offline, on its logged inputs.
use crate::{registry, run_cmd};
use anyhow::{Context, Result};
use fafp_runtime::config::Overrides;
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
    /// Run the flight's replans again on its logged inputs (target track, lidar, vehicle state,
    /// setpoints, in arrival order) with the same planning code as `companion run`, and compare each
    /// with the logged plan. With the flight's config, scene and planner the plans match; with other
    /// settings (--config, --planner) they show what those would have planned at the same moments
    /// (open loop: the vehicle and the target are the flight's).
    #[command(after_long_help = "Example (a harness run directory):
  companion log replay runs/ood_035/flight.mcap --scene runs/ood_035/scene.json
  companion log replay runs/ood_035/flight.mcap --scene runs/ood_035/scene.json --config other.toml --json")]
    Replay {
        file: PathBuf,
        /// The flight's scene JSON (its home and mission), as `companion run --scene`.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Mission TOML (default: the scene's).
        #[arg(long)]
        mission: Option<PathBuf>,
        /// Runtime config TOML the replans use (default: the built-in defaults, as `companion run`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// PX4 home in the scene ENU frame, x,y,z (default: the scene's start, as `companion run`).
        #[arg(long = "home-enu", value_parser = run_cmd::parse_vec3, allow_hyphen_values = true)]
        home_enu: Option<[f32; 3]>,
        /// Planner (overrides the config's).
        #[arg(long)]
        planner: Option<String>,
        /// Target predictor (overrides the config's).
        #[arg(long)]
        predictor: Option<String>,
        /// Print JSON (every replan) instead of a table.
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
        LogCmd::Replay { file, scene, mut mission, config, mut home_enu, planner, predictor, json } => {
            if let Some(scene) = &scene {
                run_cmd::scene_defaults(scene, &mut home_enu, &mut mission)?;
            }
            let mut cfg = run_cmd::load_config(config.as_ref())?
                .apply(Overrides { home_enu, planner, predictor, ..Default::default() })
                .context("command-line overrides")?;
            let setup = run_cmd::load_setup(mission.as_ref(), &cfg)?;
            let planner = registry::build(&registry::flown_method(&mut cfg)?)?;
            let planning = fafp_runtime::planning_loop::Planning::new(&cfg, setup, planner, registry::make_predictor_named(&cfg.predictor)?);
            let bytes = std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let s = fafp_runtime::replay::replay(&cfg, planning, &bytes).with_context(|| format!("replaying {}", file.display()))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
                return Ok(());
            }
            println!("{:>6}  {:>8}  {:>9}  {:>6}  {:>7}  speeds of the replayed prefix (m/s)", "t (s)", "logged", "replayed", "diff m", "target m");
            for p in &s.plans {
                let short = |o: &str| if o == "plan" { "plan".to_string() } else { "rejected".to_string() };
                let diff = p.max_diff_m.map_or("-".to_string(), |d| format!("{d:.3}"));
                let sp: Vec<String> = p.prefix_speeds.iter().map(|v| format!("{v:.1}")).collect();
                println!("{:>6.1}  {:>8}  {:>9}  {:>6}  {:>7.1}  {}{}", p.t, short(&p.logged), short(&p.replayed), diff, p.target_distance_m, sp.join(" "), if p.replayed == "plan" { String::new() } else { format!("  ({})", p.replayed) });
            }
            println!("{} replans: same outcome {}, same plan (within 1 cm) {}; rejected: logged {}, replayed {}; prefixes more than {} m outside seen space: {}", s.replans, s.same_outcome, s.same_plan, s.logged_failures, s.replayed_failures, fafp_runtime::replay::OUTSIDE_SEEN_M, s.outside_seen);
            Ok(())
        }
    }
}
