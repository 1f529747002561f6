//! `companion monitor`: a read-only live view of a running companion over Zenoh. Subscribes to
//! `<prefix>/status`, `<prefix>/plan`, `<prefix>/setpoint` (client mode by default), never
//! publishes, and redraws a terminal panel at `--rate` Hz (or prints one JSON line per refresh).
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use fafp_runtime::codec::plan_msg::{decode_plan, PlanView};
use fafp_runtime::config::{TlsCfg, ZenohCfg};
use fafp_runtime::zenoh_io::{self, MONITOR_SUFFIXES};
use serde_json::{json, Value};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::Wait;

#[derive(Args)]
#[command(after_long_help = "Watch a running `companion run` from anywhere its Zenoh endpoint is reachable.

Read-only: subscribes to <prefix>/status (JSON, 2 Hz), <prefix>/plan (foxglove.PosesInFrame, each
new plan) and <prefix>/setpoint (JSON, 2 Hz); it declares no publisher, so it also works through
the companion's read-only access control ([zenoh.access_control], docs/RELIABILITY.md).

Shows: phase, PX4 mode, armed/offboard, autopilot link, position, hold reason, input ages, plan
(seq, age, replan latency) and its path, the latest setpoint, the counters and rejects, and how long
ago each stream last arrived (a stream older than 2 s is marked STALE).

Examples:
  companion monitor --connect tcp/127.0.0.1:7447
  companion monitor --connect tls/vehicle.local:7448 --tls-ca ca.pem
  companion monitor --connect tcp/127.0.0.1:7447 --json --duration 5   # one JSON line per refresh
  companion monitor --connect tcp/127.0.0.1:7447 --once --json         # first status, then exit

Exit status: 0 when a status was received (with --once: as soon as one was), 1 when none arrived
(--once: within --wait; --duration: during the run) or the session could not connect.
Reference: docs/INTERFACES.md, section \"companion monitor\".")]
pub struct MonitorArgs {
    /// Zenoh endpoint of the companion (its --zenoh-listen) or of a router, e.g. tcp/127.0.0.1:7447
    /// or tls/HOST:7448 (repeatable).
    #[arg(long, required = true)]
    connect: Vec<String>,
    /// Key prefix of the companion.
    #[arg(long, default_value = "fafp/uav0")]
    prefix: String,
    /// Zenoh mode of this session: client (default; needs the endpoint) or peer.
    #[arg(long, default_value = "client")]
    mode: String,
    /// CA certificate (PEM) that signed the companion's/router's TLS certificate (tls/ endpoints).
    #[arg(long = "tls-ca")]
    tls_ca: Option<PathBuf>,
    /// A Zenoh JSON5 config file loaded first (e.g. a client certificate for mutual TLS).
    #[arg(long = "zenoh-config")]
    zenoh_config: Option<PathBuf>,
    /// Print one JSON object per refresh (machine readable) instead of the terminal panel.
    #[arg(long)]
    json: bool,
    /// Print once, as soon as the first status arrived (waits up to --wait), then exit.
    #[arg(long)]
    once: bool,
    /// With --once: how long to wait for the first status (s).
    #[arg(long, default_value_t = 10.0)]
    wait: f64,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Refresh rate (Hz).
    #[arg(long, default_value_t = 4.0)]
    rate: f64,
}

/// The latest sample of one stream and when it arrived.
#[derive(Default)]
struct Stream {
    last: Option<Vec<u8>>,
    at: Option<Instant>,
    /// Local Unix time at arrival (for the status: clock offset + transport delay vs its stamp).
    at_unix: f64,
    count: u64,
    first_at: Option<Instant>,
}

impl Stream {
    fn age(&self, now: Instant) -> Option<f64> {
        self.at.map(|t| now.duration_since(t).as_secs_f64())
    }
    fn rate(&self) -> Option<f64> {
        match (self.first_at, self.at) {
            (Some(a), Some(b)) if self.count > 1 && b > a => Some((self.count - 1) as f64 / b.duration_since(a).as_secs_f64()),
            _ => None,
        }
    }
}

const STALE_S: f64 = 2.0;

fn unix() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

pub fn run(a: MonitorArgs) -> Result<()> {
    if !(a.rate.is_finite() && (0.2..=20.0).contains(&a.rate)) {
        bail!("--rate must be within 0.2–20 Hz");
    }
    if a.duration.is_some_and(|d| !(d.is_finite() && d > 0.0)) || !(a.wait.is_finite() && a.wait > 0.0) {
        bail!("--duration and --wait must be > 0 s");
    }
    let cfg = ZenohCfg {
        mode: a.mode.clone(),
        connect: a.connect.clone(),
        listen: vec![],
        multicast_scouting: false,
        prefix: a.prefix.clone(),
        config_file: a.zenoh_config.as_ref().map(|p| p.to_string_lossy().into_owned()).unwrap_or_default(),
        access_control: Default::default(),
        tls: TlsCfg { root_ca_certificate: a.tls_ca.as_ref().map(|p| p.to_string_lossy().into_owned()).unwrap_or_default(), ..Default::default() },
        ..Default::default()
    };
    if !matches!(cfg.mode.as_str(), "client" | "peer") {
        bail!("--mode must be client or peer");
    }
    let session = zenoh::open(zenoh_io::config(&cfg)?).wait().map_err(|e| anyhow!("{e}")).with_context(|| format!("connecting to {}", a.connect.join(", ")))?;
    let streams: Arc<Mutex<[Stream; 3]>> = Arc::new(Mutex::new(Default::default()));
    let mut subs = vec![];
    for (i, suffix) in MONITOR_SUFFIXES.iter().enumerate() {
        let st = streams.clone();
        let sub = session
            .declare_subscriber(zenoh_io::key(&a.prefix, suffix))
            .callback(move |sample| {
                let now = Instant::now();
                let mut g = st.lock().unwrap_or_else(|e| e.into_inner());
                let s = &mut g[i];
                s.last = Some(sample.payload().to_bytes().into_owned());
                s.at = Some(now);
                s.at_unix = unix();
                s.count += 1;
                s.first_at.get_or_insert(now);
            })
            .wait()
            .map_err(|e| anyhow!("subscribing to {}/{suffix}: {e}", a.prefix))?;
        subs.push(sub);
    }
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let _ = ctrlc::set_handler(move || s2.store(true, Ordering::SeqCst));

    let tty = std::io::stdout().is_terminal() && !a.json;
    let start = Instant::now();
    let period = Duration::from_secs_f64(1.0 / a.rate);
    let mut out = std::io::stdout().lock();
    let mut next = start;
    let got_status = loop {
        next += period;
        let now = Instant::now();
        let have_status = streams.lock().unwrap_or_else(|e| e.into_inner())[0].count > 0;
        let finished = stop.load(Ordering::SeqCst) || a.duration.is_some_and(|d| now.duration_since(start).as_secs_f64() >= d);
        if a.once {
            if have_status {
                // Give the setpoint (published right after the status) a moment to arrive.
                std::thread::sleep(Duration::from_millis(150));
                let v = snapshot(&streams.lock().unwrap_or_else(|e| e.into_inner()), Instant::now(), &a);
                emit(&mut out, &v, a.json, false)?;
                break true;
            }
            if finished || now.duration_since(start).as_secs_f64() >= a.wait {
                break false;
            }
        } else {
            let v = snapshot(&streams.lock().unwrap_or_else(|e| e.into_inner()), now, &a);
            emit(&mut out, &v, a.json, tty)?;
            if finished {
                break have_status;
            }
        }
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    };
    drop(subs);
    let _ = session.close().wait();
    if !got_status {
        bail!("no status received on {}/status from {}", a.prefix, a.connect.join(", "));
    }
    Ok(())
}

fn plan_json(p: &PlanView) -> Value {
    let n = p.positions.len();
    let length: f64 = p.positions.windows(2).map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2) + (w[1][2] - w[0][2]).powi(2)).sqrt()).sum();
    json!({"t0": p.t0, "frame_id": p.frame_id, "poses": n, "first": p.positions.first(), "last": p.positions.last(), "length_m": length})
}

/// Everything the monitor knows now, as one JSON object (what `--json` prints).
fn snapshot(s: &[Stream; 3], now: Instant, a: &MonitorArgs) -> Value {
    let parse = |st: &Stream| st.last.as_ref().and_then(|b| serde_json::from_slice::<Value>(b).ok());
    let status = parse(&s[0]);
    let setpoint = parse(&s[2]);
    let plan = s[1].last.as_ref().and_then(|b| decode_plan(b)).map(|p| plan_json(&p));
    let stamp_lag = status.as_ref().and_then(|v| v["stamp"].as_f64()).map(|t| s[0].at_unix - t);
    let streams: serde_json::Map<String, Value> = MONITOR_SUFFIXES
        .iter()
        .zip(s.iter())
        .map(|(k, st)| {
            let age = st.age(now);
            (k.to_string(), json!({"received": st.count, "age_s": age, "rate_hz": st.rate(), "stale": age.is_none_or(|x| x > STALE_S)}))
        })
        .collect();
    json!({
        "t": unix(), "prefix": a.prefix, "connect": a.connect,
        "status": status, "setpoint": setpoint, "plan": plan,
        "streams": streams,
        // Local arrival time minus the status stamp: transport delay plus the clock offset between the computers.
        "status_stamp_lag_s": stamp_lag,
    })
}

fn emit(out: &mut impl Write, v: &Value, json: bool, tty: bool) -> Result<()> {
    if json {
        writeln!(out, "{v}")?;
    } else {
        let text = render(v);
        if tty {
            // Home + clear screen, then the panel.
            write!(out, "\x1b[H\x1b[2J{text}")?;
        } else {
            writeln!(out, "{text}")?;
        }
    }
    out.flush()?;
    Ok(())
}

fn f(v: &Value, path: &[&str]) -> Option<f64> {
    path.iter().try_fold(v, |v, k| v.get(*k)).and_then(|x| x.as_f64())
}
fn secs(x: Option<f64>) -> String {
    x.map(|x| format!("{x:.2} s")).unwrap_or_else(|| "—".into())
}
fn ms(x: Option<f64>) -> String {
    x.map(|x| format!("{:.1} ms", x * 1e3)).unwrap_or_else(|| "—".into())
}
fn yes(v: &Value) -> &'static str {
    match v.as_bool() {
        Some(true) => "yes",
        Some(false) => "no",
        None => "—",
    }
}
fn vec3(v: &Value) -> String {
    match v.as_array() {
        Some(a) if a.len() == 3 => format!("({:.2}, {:.2}, {:.2})", a[0].as_f64().unwrap_or(f64::NAN), a[1].as_f64().unwrap_or(f64::NAN), a[2].as_f64().unwrap_or(f64::NAN)),
        _ => "—".into(),
    }
}
fn text(v: &Value) -> String {
    match v {
        Value::Null => "—".into(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The terminal panel for one snapshot.
fn render(v: &Value) -> String {
    let mut o = String::new();
    let mut line = |s: String| {
        o.push_str(&s);
        o.push('\n');
    };
    line(format!("companion monitor — {} via {}", text(&v["prefix"]), v["connect"].as_array().map(|a| a.iter().map(text).collect::<Vec<_>>().join(", ")).unwrap_or_default()));
    let streams = &v["streams"];
    let stream = |k: &str| {
        let s = &streams[k];
        let n = s["received"].as_u64().unwrap_or(0);
        if n == 0 {
            format!("{k} never")
        } else {
            let rate = s["rate_hz"].as_f64().map(|r| format!(", {r:.1} Hz")).unwrap_or_default();
            format!("{k} {} ago (#{n}{rate}){}", secs(s["age_s"].as_f64()), if s["stale"].as_bool() == Some(true) { " STALE" } else { "" })
        }
    };
    line(format!("streams    {}   {}   {}", stream("status"), stream("plan"), stream("setpoint")));
    let st = &v["status"];
    if st.is_null() {
        line(format!("waiting for {}/status …", text(&v["prefix"])));
        return o;
    }
    line(format!(
        "phase      {:<16} mode {} (custom_mode {})   armed {}   offboard {}",
        text(&st["phase"]),
        text(&st["mode"]),
        text(&st["custom_mode"]),
        yes(&st["armed"]),
        yes(&st["offboard"])
    ));
    line(format!(
        "autopilot  {} ({})   position ENU {}   hold {}",
        if st["autopilot_connected"].as_bool() == Some(true) { "connected" } else { "NOT CONNECTED" },
        f(st, &["heartbeat_age_s"]).map(|a| format!("heartbeat {a:.2} s ago")).unwrap_or_else(|| "no heartbeat yet".into()),
        vec3(&st["position_enu"]),
        text(&st["hold_reason"])
    ));
    let inp = &st["inputs"];
    line(format!(
        "inputs     target {}   lidar {}   fresh {}{}",
        secs(f(inp, &["target_age_s"])),
        secs(f(inp, &["lidar_age_s"])),
        yes(&inp["fresh"]),
        inp["stale_reason"].as_str().map(|r| format!(" ({r})")).unwrap_or_default()
    ));
    let p = &st["plan"];
    line(format!(
        "plan       seq {}   age {}   valid {}   replan latency {} (mean {}, max {})",
        text(&p["seq"]),
        secs(f(p, &["age_s"])),
        yes(&p["valid"]),
        ms(f(p, &["latency_s"])),
        ms(f(p, &["mean_latency_s"])),
        ms(f(p, &["max_latency_s"]))
    ));
    let pl = &v["plan"];
    if !pl.is_null() {
        line(format!("           path {} poses {} → {}, {:.1} m", text(&pl["poses"]), vec3(&pl["first"]), vec3(&pl["last"]), pl["length_m"].as_f64().unwrap_or(0.0)));
    }
    let sp = &v["setpoint"];
    if !sp.is_null() {
        let speed = sp["velocity"].as_array().map(|a| a.iter().filter_map(|x| x.as_f64()).map(|x| x * x).sum::<f64>().sqrt());
        line(format!(
            "setpoint   {:<6} pos {}   vel {} |v| {}   yaw {}",
            text(&sp["source"]),
            vec3(&sp["position"]),
            vec3(&sp["velocity"]),
            speed.map(|s| format!("{s:.2} m/s")).unwrap_or_else(|| "—".into()),
            sp["yaw"].as_f64().map(|y| format!("{:.1}°", y.to_degrees())).unwrap_or_else(|| "—".into())
        ));
    }
    let c = &st["counters"];
    let n = |k: &str| text(&c[k]);
    line(format!(
        "counters   tracks {}  clouds {} (empty {}, dropped points {})  rejected {}  replans {}  planner failures {}",
        n("tracks"), n("clouds"), n("empty_clouds"), n("dropped_points"), n("rejected"), n("replans"), n("planner_failures")
    ));
    line(format!(
        "           setpoints {}  clamped {}  tick overruns {}  commands {}  mavlink rx {} (errors {})",
        n("setpoints"), n("clamped_setpoints"), n("tick_overruns"), n("commands"), n("mavlink_rx"), n("mavlink_rx_errors")
    ));
    if c["rejects"].as_object().is_some_and(|m| !m.is_empty()) {
        line(format!("rejects    {}", c["rejects"]));
    }
    if !st["last_planner_error"].is_null() {
        line(format!("planner    last error: {}", text(&st["last_planner_error"])));
    }
    if let Some(lag) = v["status_stamp_lag_s"].as_f64() {
        line(format!("clock      status arrives {lag:+.3} s after its stamp (transport + clock offset)"));
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn render_handles_missing_and_full_status() {
        let empty = json!({"prefix": "p", "connect": ["tcp/x:1"], "status": null, "streams": {"status": {"received": 0}, "plan": {"received": 0}, "setpoint": {"received": 0}}});
        assert!(render(&empty).contains("waiting for p/status"));
        let full = json!({"prefix": "p", "connect": ["tcp/x:1"],
            "status": {"phase": "follow", "mode": "OFFBOARD", "armed": true, "offboard": true, "autopilot_connected": true,
                       "position_enu": [1.0, 2.0, 3.0], "inputs": {"target_age_s": 0.1, "fresh": true},
                       "plan": {"seq": 3, "latency_s": 0.05}, "counters": {"tracks": 7, "rejects": {"track/malformed": 1}}},
            "setpoint": {"source": "plan", "position": [1.0, 2.0, 3.0], "velocity": [3.0, 4.0, 0.0], "yaw": 0.5},
            "plan": {"poses": 65, "first": [0.0, 0.0, 2.5], "last": [9.0, 0.0, 2.5], "length_m": 9.0},
            "streams": {"status": {"received": 4, "age_s": 0.2, "rate_hz": 2.0, "stale": false}, "plan": {"received": 0}, "setpoint": {"received": 4, "age_s": 3.0, "stale": true}}});
        let r = render(&full);
        for want in ["follow", "OFFBOARD", "tracks 7", "5.00 m/s", "track/malformed", "setpoint 3.00 s ago (#4) STALE", "plan never", "50.0 ms"] {
            assert!(r.contains(want), "missing `{want}` in\n{r}");
        }
    }
}
