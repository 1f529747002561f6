//! # fafp-test-autopilot — the Rust tests fly against the harness's PX4 emulator
//!
//! There is one PX4 emulator in this project, `sitl_harness`'s (PX4 v1.16's commander rules,
//! multicopter controller and a quadrotor model). This crate starts it as
//! `python -m sitl_harness autopilot --remote PORT --record FILE`, sending to the companion's
//! `udpin` port as PX4 does, and on [`Emulator::stop`] reads back what it saw on the wire
//! (sitl_harness/peer_record.py): the setpoints with their kernel receive stamps, the commands and the
//! results it answered, the companion's heartbeats, and when it armed and entered OFFBOARD.
//!
//! The interpreter is `$FAFP_PYTHON`, else the repository's `.venv/bin/python` (made by
//! `scripts/setup_venv`, which `scripts/test` runs first). A dev-dependency only.
use serde::Deserialize;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// MAV_RESULT values the tests look at.
pub const ACCEPTED: u8 = 0;
pub const TEMPORARILY_REJECTED: u8 = 1;
/// MAV_CMD ids.
pub const CMD_ARM: u16 = 400;
pub const CMD_SET_MODE: u16 = 176;

/// One SET_POSITION_TARGET_LOCAL_NED as the emulator received it.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct SetpointRx {
    /// Unix time (s) at which the kernel received the datagram.
    pub t: f64,
    pub pos: [f32; 3],
    pub vel: [f32; 3],
    pub yaw: f32,
    pub type_mask: u16,
    /// MAV_FRAME (1 = LOCAL_NED).
    pub frame: u8,
}

impl SetpointRx {
    pub fn frame_local_ned(&self) -> bool {
        self.frame == 1
    }
}

/// What the emulator saw; times are Unix seconds.
#[derive(Clone, Debug, Default, Deserialize)]
pub struct Record {
    pub setpoints: Vec<SetpointRx>,
    /// (t, command id) of every COMMAND_LONG / COMMAND_INT.
    pub commands: Vec<(f64, u16)>,
    /// (t, command id, MAV_RESULT) of every COMMAND_ACK sent, in order.
    pub acks: Vec<(f64, u16, u8)>,
    /// (t, MAV_TYPE, component id) of every heartbeat received.
    pub heartbeats: Vec<(f64, u8, u8)>,
    pub armed_at: Option<f64>,
    pub offboard_since: Option<f64>,
}

/// The harness's emulator, running as a child process.
pub struct Emulator {
    child: Option<Child>,
    record: PathBuf,
    dir: PathBuf,
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn python() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("FAFP_PYTHON") {
        return Ok(PathBuf::from(p));
    }
    let venv = repo_root().join(".venv/bin/python");
    if venv.exists() {
        return Ok(venv);
    }
    Err(format!(
        "these tests fly against sitl_harness's PX4 emulator and found no Python for it: run scripts/setup_venv \
         (makes {}) or set FAFP_PYTHON",
        venv.display()
    ))
}

impl Emulator {
    /// Start the emulator sending to the companion's `udpin` port on 127.0.0.1 and wait until it
    /// has bound its own port.
    pub fn start(companion_port: u16) -> Result<Self, String> {
        let py = python()?;
        let dir = std::env::temp_dir().join(format!("fafp-emulator-{}-{companion_port}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let record = dir.join("record.json");
        let mut child = Command::new(&py)
            .args(["-m", "sitl_harness", "autopilot", "--bind", "0", "--remote", &companion_port.to_string()])
            .arg("--record")
            .arg(&record)
            .current_dir(repo_root())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("starting {} -m sitl_harness autopilot: {e}", py.display()))?;
        let stdout = child.stdout.take().ok_or("no stdout")?;
        let (tx, rx) = std::sync::mpsc::channel();
        // Keep reading so the child never blocks on a full pipe.
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut emulator = Emulator { child: Some(child), record, dir };
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            match rx.recv_timeout(Duration::from_millis(200)) {
                Ok(line) if line.starts_with("autopilot: bound udp") => return Ok(emulator),
                Ok(_) => {}
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(format!("the emulator exited before binding: {:?}", emulator.wait()));
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) if Instant::now() > deadline => {
                    return Err("the emulator did not bind within 30 s".into());
                }
                Err(_) => {}
            }
        }
    }

    fn wait(&mut self) -> Option<std::process::ExitStatus> {
        self.child.take().and_then(|mut c| c.wait().ok())
    }

    /// Stop it (SIGTERM, as Ctrl-C) and read what it recorded.
    pub fn stop(mut self) -> Result<Record, String> {
        if let Some(c) = &self.child {
            let _ = Command::new("kill").args(["-TERM", &c.id().to_string()]).status();
        }
        let status = self.wait();
        let text = std::fs::read_to_string(&self.record)
            .map_err(|e| format!("the emulator (exit {status:?}) left no record {}: {e}", self.record.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", self.record.display()))
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Intervals between consecutive received setpoints (s).
pub fn intervals(sp: &[SetpointRx]) -> Vec<f64> {
    sp.windows(2).map(|w| w[1].t - w[0].t).collect()
}

/// p50, p99 and max of |interval − nominal| in milliseconds.
pub fn jitter_ms(intervals: &[f64], nominal: f64) -> (f64, f64, f64) {
    let mut d: Vec<f64> = intervals.iter().map(|i| (i - nominal).abs() * 1e3).collect();
    if d.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    d.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| d[((d.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99), d[d.len() - 1])
}
