//! `companion` — the FAFP companion-computer application.
//!
//! Subcommands: `scene` (export one benchmark episode as JSON), `bench` (the fixed ID/OOD benchmark),
//! `plot` (top-view figure of one episode). The binary owns all I/O; planning lives in `fafp-core`.
mod bench;
mod calibrate;
mod clock;
mod data_cmd;
mod log_cmd;
mod missions;
mod paper_report;
mod paper_suite;
mod monitor_cmd;
mod plot;
mod registry;
mod report;
mod run_cmd;
mod scene_cmd;
mod target_tracks;
mod train_cmd;
mod train_predictor_cmd;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "companion", version, about = "FAFP companion: future-aware flow planning for safe UAV target following", long_about = None)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Export one benchmark episode (obstacles, target track, UAV start, surface cloud) as JSON.
    Scene(scene_cmd::SceneArgs),
    /// Run the fixed ID/OOD benchmark and write summary.json, tables.md, episodes.csv.
    Bench(bench::BenchArgs),
    /// Draw a top view of one episode with each method's executed path (PNG).
    Plot(plot::PlotArgs),
    /// Expert demonstrations (RRT*, RRTConnect, BIT*, PRM*) as scene-aligned JSONL for training.
    Data(data_cmd::DataArgs),
    /// Fly: Zenoh inputs → planner → 20 Hz PX4 offboard setpoints over MAVLink, MCAP flight log.
    Run(run_cmd::RunArgs),
    /// Inspect an MCAP flight log (`companion log summary FILE`).
    Log(log_cmd::LogArgs),
    /// Watch a running companion over Zenoh, read-only: status, plan, setpoint, live (or --json).
    Monitor(monitor_cmd::MonitorArgs),
    /// Train the flow planner (`planner`: base / v-pred) or the gated future adapter (`adapter`).
    Train(train_cmd::TrainArgs),
    /// Train the Mamba target predictor on the expert data and run its quality probe.
    TrainPredictor(train_predictor_cmd::TrainPredictorArgs),
}

fn main() {
    let cli = Cli::parse();
    let res = match cli.cmd {
        Cmd::Scene(a) => scene_cmd::run(a),
        Cmd::Bench(a) => bench_cmd(a),
        Cmd::Plot(a) => plot::run(a),
        Cmd::Data(a) => data_cmd::run(a),
        Cmd::Run(a) => run_cmd::run(a),
        Cmd::Log(a) => log_cmd::run(a),
        Cmd::Monitor(a) => monitor_cmd::run(a),
        Cmd::Train(a) => train_cmd::run(a),
        Cmd::TrainPredictor(a) => train_predictor_cmd::run(a),
    };
    if let Err(e) = res {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// `companion bench`: the calibration check, a paper suite, or one benchmark run.
fn bench_cmd(a: bench::BenchArgs) -> anyhow::Result<()> {
    if a.calibrate {
        return calibrate::run(&a);
    }
    if a.mission.is_empty() {
        if let Some((_, version)) = paper_suite::SUITES.iter().find(|(name, _)| *name == a.suite) {
            return paper_suite::run(&a, *version);
        }
    }
    bench::run(a)
}
