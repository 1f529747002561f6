//! `companion run`: argument parsing and wiring only; the runtime lives in `fafp-runtime`.
use crate::registry;
use anyhow::{anyhow, Context, Result};
use clap::Args;
use fafp_types::protocol::ReplanSetup;
use fafp_runtime::config::{CompanionConfig, Overrides};
use fafp_runtime::Companion;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[derive(Args)]
#[command(after_long_help = "Fly the target-following planner on a PX4 vehicle.

Inputs over Zenoh: <prefix>/target/track (JSON) and <prefix>/lidar/points (foxglove.PointCloud).
Vehicle over MAVLink 2: HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE in; 1 Hz HEARTBEAT (onboard
controller, component 191), COMMAND_LONG and 20 Hz SET_POSITION_TARGET_LOCAL_NED out.
Handshake: wait for the autopilot heartbeat → stream hold setpoints ≥ 1 s → arm (with --arm or
[offboard] arm; else wait for the pilot to arm) → DO_SET_MODE OFFBOARD, confirmed from the heartbeat
→ climb to the following altitude (the mission's, or [flight] without one) → follow the plan.
Stale target (> 1 s) or lidar (> 0.5 s) → hold. Leaving OFFBOARD is not fought (configurable).
SIGINT/SIGTERM: hold, optional land, finalise the MCAP log, exit 0; a second signal exits at once.
Monitoring out: <prefix>/status, <prefix>/setpoint (JSON), <prefix>/plan (foxglove.PosesInFrame).
Watch it with `companion monitor --connect ENDPOINT`. Remote sessions can be made read-only
([zenoh.access_control]) and the link TLS ([zenoh.tls]); the MCAP log survives a kill up to the last
0.5 s flush (docs/RELIABILITY.md).
Full reference: docs/INTERFACES.md, section \"companion run\"; every config key: mission_configs/companion.toml.")]
pub struct RunArgs {
    /// Runtime config TOML (strict; default: built-in defaults = mission_configs/companion.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Mission TOML (rollout: horizon, dt, history, k_exec, R_obs, M; uav: limits, altitude band; target.altitude).
    /// Benchmark mission TOML whose limits (uav.max_speed, max_accel, altitude_band) and following
    /// altitude (target.altitude) the flight uses. With --scene: mission_configs/<scene.mission>.toml
    /// (cwd or next to the scene). Neither: the config's [flight] section (a real vehicle).
    #[arg(long)]
    mission: Option<PathBuf>,
    /// Scene JSON (`companion scene` output): home_enu defaults to (uav_start.x, uav_start.y, 0) and the
    /// mission to the scene's. Only the start pose and mission name are read — obstacles are never used.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Output directory: the flight log goes to DIR/flight.mcap unless --log is given.
    #[arg(long)]
    out: Option<PathBuf>,
    /// MAVLink URL: udpin:HOST:PORT (bind, reply to sender; default udpin:0.0.0.0:14540) or udpout:HOST:PORT.
    #[arg(long)]
    mavlink: Option<String>,
    /// Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable; replaces the config's list).
    #[arg(long = "zenoh-listen")]
    zenoh_listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable; replaces the config's list).
    #[arg(long = "zenoh-connect")]
    zenoh_connect: Vec<String>,
    /// Zenoh mode: peer or client.
    #[arg(long = "zenoh-mode")]
    zenoh_mode: Option<String>,
    /// Zenoh key prefix (default fafp/uav0).
    #[arg(long)]
    prefix: Option<String>,
    /// PX4 home (local-NED origin) in the scene ENU frame: x,y,z metres.
    #[arg(long = "home-enu", value_parser = parse_vec3, allow_hyphen_values = true)]
    home_enu: Option<[f32; 3]>,
    /// MCAP flight log path.
    #[arg(long)]
    log: Option<String>,
    /// Method: a preset name (`companion method` lists them) or a method file (*.toml); overrides
    /// the config's `planner`.
    #[arg(long)]
    planner: Option<String>,
    /// Target predictor (overrides the config's `predictor`): `learned` (the default; its weights
    /// are loaded and checked before anything starts) or `constant-velocity`.
    #[arg(long)]
    predictor: Option<String>,
    /// Arm the vehicle ourselves after the pre-stream (`[offboard] arm = true`): for SITL, the demo
    /// and the harness. Without it (the default) the companion streams hold setpoints and waits for
    /// the pilot to arm.
    #[arg(long)]
    arm: bool,
}

pub fn parse_vec3(s: &str) -> std::result::Result<[f32; 3], String> {
    let v: Vec<f32> = s.split(',').map(|x| x.trim().parse::<f32>().map_err(|e| format!("`{x}`: {e}"))).collect::<std::result::Result<_, _>>()?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!("expected x,y,z (three finite numbers), got `{s}`")),
    }
}

/// The runtime config from `path` (strict), or the built-in defaults.
pub fn load_config(path: Option<&PathBuf>) -> Result<CompanionConfig> {
    match path {
        Some(p) => CompanionConfig::from_toml(&std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
            .with_context(|| format!("config {}", p.display())),
        None => Ok(CompanionConfig::default()),
    }
}

/// What each replan needs of the vehicle: from the mission at `path` (a benchmark scene's, as the
/// harness flies), or on a real vehicle from the config's [flight] limits and altitude, with the
/// paper's rollout.
pub fn load_setup(path: Option<&PathBuf>, cfg: &CompanionConfig) -> Result<ReplanSetup> {
    match path {
        Some(path) => mission_setup(path),
        None => {
            let f = &cfg.flight;
            ReplanSetup::for_flight(f.max_speed, f.max_accel, f.altitude_band, f.altitude).context("config [flight]")
        }
    }
}

#[cfg(feature = "lab")]
fn mission_setup(path: &PathBuf) -> Result<ReplanSetup> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(fafp_bench::mission::Mission::from_toml(&text).with_context(|| format!("mission {}", path.display()))?.replan_setup())
}

/// The flight-only build has no benchmark code to read a mission with.
#[cfg(not(feature = "lab"))]
fn mission_setup(path: &PathBuf) -> Result<ReplanSetup> {
    Err(anyhow!(
        "mission {}: this is the flight-only build (no benchmark code), which flies from the config's [flight] section; \
         benchmark missions and scenes (--mission, --scene) need the full build (`cargo build --release -p companion`)",
        path.display()
    ))
}

/// With a scene: its home (the default of `home_enu`) and, unless given, its mission's file.
pub fn scene_defaults(scene: &PathBuf, home_enu: &mut Option<[f32; 3]>, mission: &mut Option<PathBuf>) -> Result<()> {
    let (home, name) = read_scene(scene)?;
    home_enu.get_or_insert(home);
    if mission.is_none() {
        *mission = Some(find_mission(&name, scene)?);
    }
    Ok(())
}

/// (home_enu, mission name) from a scene file.
fn read_scene(p: &PathBuf) -> Result<([f32; 3], String)> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
        .with_context(|| format!("scene {}", p.display()))?;
    let pos = &v["uav_start"]["position"];
    let (x, y) = (pos[0].as_f64(), pos[1].as_f64());
    let (Some(x), Some(y)) = (x, y) else { return Err(anyhow!("scene {}: no uav_start.position", p.display())) };
    let name = v["mission"].as_str().ok_or_else(|| anyhow!("scene {}: no mission name", p.display()))?;
    Ok(([x as f32, y as f32, 0.0], name.to_string()))
}

fn find_mission(name: &str, scene: &std::path::Path) -> Result<PathBuf> {
    let file = format!("{name}.toml");
    let mut candidates = vec![PathBuf::from("mission_configs").join(&file)];
    for dir in scene.ancestors().skip(1) {
        candidates.push(dir.join("mission_configs").join(&file));
    }
    candidates.into_iter().find(|c| c.is_file()).ok_or_else(|| anyhow!("mission `{name}` of the scene not found under mission_configs/; pass --mission"))
}

pub fn run(mut a: RunArgs) -> Result<()> {
    if let Some(scene) = &a.scene {
        scene_defaults(scene, &mut a.home_enu, &mut a.mission)?;
    }
    if let (None, Some(out)) = (&a.log, &a.out) {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        a.log = Some(out.join("flight.mcap").to_string_lossy().into_owned());
    }
    let base = load_config(a.config.as_ref())?;
    let mut cfg = base
        .apply(Overrides {
            mavlink_url: a.mavlink,
            zenoh_mode: a.zenoh_mode,
            zenoh_connect: a.zenoh_connect,
            zenoh_listen: a.zenoh_listen,
            prefix: a.prefix,
            home_enu: a.home_enu,
            log_path: a.log,
            planner: a.planner,
            predictor: a.predictor,
            arm: a.arm.then_some(true),
        })
        .context("command-line overrides")?;
    let setup = load_setup(a.mission.as_ref(), &cfg)?;
    let planner = registry::build(&registry::flown_method(&mut cfg)?).with_context(|| format!("planner {}", cfg.planner))?;
    let predictor = registry::make_predictor_named(&cfg.predictor)?;
    eprintln!("companion run: planner {}, predictor {}, mavlink {}, zenoh {} listen {:?} connect {:?}, prefix {}, home_enu {:?}, log {}",
        cfg.planner, cfg.predictor, cfg.mavlink.url, cfg.zenoh.mode, cfg.zenoh.listen, cfg.zenoh.connect, cfg.zenoh.prefix, cfg.home_enu,
        if cfg.log.path.is_empty() { "off" } else { &cfg.log.path });
    let comp = Companion::start(cfg, setup, planner, predictor).context("starting the runtime")?;
    let stop = comp.stop_flag();
    let again = Arc::new(AtomicBool::new(false));
    ctrlc::set_handler(move || {
        if again.swap(true, Ordering::SeqCst) {
            eprintln!("companion: second signal, exiting now (log not finalised)");
            std::process::exit(130);
        }
        eprintln!("companion: stop requested (hold, then exit; signal again to exit at once)");
        stop.store(true, Ordering::SeqCst);
    })
    .map_err(|e| anyhow!("installing the signal handler: {e}"))?;
    while !comp.finished() {
        std::thread::sleep(Duration::from_millis(50));
    }
    let summary = comp.join().context("shutting down")?;
    eprintln!("companion: done; log counts {:?}", summary.log_counts);
    Ok(())
}
