//! `companion` — the FAFP companion-computer application.
//!
//! Flight: `run` (Zenoh inputs → planner → 20 Hz PX4 offboard setpoints, MCAP log), `monitor`, `log`,
//! `method`. With the default feature `lab` also the laboratory: `scene`, `bench` (the fixed ID/OOD benchmark,
//! its calibration and the paper suite), `plot`, `data` (expert demonstrations), `train` and
//! `train-predictor`. `cargo build --release -p companion --no-default-features` builds the flight
//! binary alone (no benchmark, plotting or training code; docs/GUIDE.md, "Deploy on a vehicle").
//! The binary owns all I/O; the methods live in `fafp-plan`, the benchmark in `fafp-bench`.
mod log_cmd;
mod method_cmd;
#[cfg(feature = "lab")]
mod missions;
mod monitor_cmd;
// Serves the flight commands and the laboratory; parts are unused in a flight-only build.
#[cfg_attr(not(feature = "lab"), allow(dead_code))]
mod registry;
mod run_cmd;
#[cfg(feature = "lab")]
mod scene_cmd;

/// The laboratory's modules: only with the feature `lab`.
macro_rules! lab_modules {
    ($($m:ident),* $(,)?) => { $(#[cfg(feature = "lab")] mod $m;)* };
}
lab_modules!(bench, calibrate, clock, data_cmd, paper_report, paper_suite, plot, report, target_tracks, train_cmd, train_predictor_cmd);

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "companion", version, about = "FAFP companion: future-aware flow planning for safe UAV target following", long_about = None)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    #[cfg(feature = "lab")]
    /// Export one benchmark episode (obstacles, target track, UAV start, surface cloud) as JSON.
    Scene(scene_cmd::SceneArgs),
    #[cfg(feature = "lab")]
    /// Run the fixed ID/OOD benchmark and write summary.json, tables.md, episodes.csv.
    Bench(bench::BenchArgs),
    #[cfg(feature = "lab")]
    /// Draw a top view of one episode with each method's executed path (PNG).
    Plot(plot::PlotArgs),
    #[cfg(feature = "lab")]
    /// Expert demonstrations (RRT*, RRTConnect, BIT*, PRM*) as scene-aligned JSONL for training.
    Data(data_cmd::DataArgs),
    /// Fly: Zenoh inputs → planner → 20 Hz PX4 offboard setpoints over MAVLink, MCAP flight log.
    Run(run_cmd::RunArgs),
    /// List the method presets, or print one (or a method file) as the TOML of a method file.
    Method(method_cmd::MethodArgs),
    /// Inspect an MCAP flight log (`companion log summary FILE`).
    Log(log_cmd::LogArgs),
    /// Watch a running companion over Zenoh, read-only: status, plan, setpoint, live (or --json).
    Monitor(monitor_cmd::MonitorArgs),
    #[cfg(feature = "lab")]
    /// Train the flow planner (`planner`: base / v-pred) or the gated future adapter (`adapter`).
    Train(train_cmd::TrainArgs),
    #[cfg(feature = "lab")]
    /// Train the Mamba target predictor on the expert data and run its quality probe.
    TrainPredictor(train_predictor_cmd::TrainPredictorArgs),
}

fn main() {
    let cli = Cli::parse();
    let res = match cli.cmd {
        #[cfg(feature = "lab")]
        Cmd::Scene(a) => scene_cmd::run(a),
        #[cfg(feature = "lab")]
        Cmd::Bench(a) => bench_cmd(a),
        #[cfg(feature = "lab")]
        Cmd::Plot(a) => plot::run(a),
        #[cfg(feature = "lab")]
        Cmd::Data(a) => data_cmd::run(a),
        Cmd::Run(a) => run_cmd::run(a),
        Cmd::Log(a) => log_cmd::run(a),
        Cmd::Method(a) => method_cmd::run(a),
        Cmd::Monitor(a) => monitor_cmd::run(a),
        #[cfg(feature = "lab")]
        Cmd::Train(a) => train_cmd::run(a),
        #[cfg(feature = "lab")]
        Cmd::TrainPredictor(a) => train_predictor_cmd::run(a),
    };
    if let Err(e) = res {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

#[cfg(feature = "lab")]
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
