//! Shared setup of the `companion run` process tests: free loopback ports, the child process, a
//! Zenoh session in this process, the input publisher. Loopback (127.0.0.1) only.
#![allow(dead_code)]
use fafp_runtime::codec::cloud::encode_cloud;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::Wait;

pub fn free_udp() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}
pub fn free_tcp() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}
pub fn unix() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64()
}
pub fn root() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../..").to_string()
}
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_companion")
}

/// A fresh temp directory for one test (removed by the test on success).
pub fn temp_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("fafp-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `companion run` with the shipped config (unless `extra` has `--config`), the forest mission,
/// the direct-chase planner, MAVLink on `udpin:127.0.0.1:mav`, plus `extra`.
pub fn spawn_companion(mav: u16, extra: &[String]) -> Child {
    let root = root();
    let mut cmd = Command::new(bin());
    cmd.arg("run");
    if !extra.iter().any(|a| a == "--config") {
        cmd.args(["--config", &format!("{root}/mission_configs/companion.toml")]);
    }
    cmd.args(["--mission", &format!("{root}/mission_configs/id_forest_medium.toml")])
        .args(["--mavlink", &format!("udpin:127.0.0.1:{mav}"), "--planner", "direct-chase", "--arm"])
        .args(extra)
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn companion")
}

pub fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// A Zenoh session in this process (no scouting) with extra `key = json5` settings.
pub fn session(mode: &str, connect: &str, extra: &[(&str, String)]) -> zenoh::Result<zenoh::Session> {
    let mut zc = zenoh::Config::default();
    zc.insert_json5("mode", &format!("{mode:?}")).unwrap();
    zc.insert_json5("scouting/multicast/enabled", "false").unwrap();
    zc.insert_json5("connect/endpoints", &format!(r#"["{connect}"]"#)).unwrap();
    for (k, v) in extra {
        zc.insert_json5(k, v).unwrap();
    }
    zenoh::open(zc).wait()
}

/// A peer session connected to the companion's listen endpoint; waits until it is connected
/// (the companion may still be starting) and 300 ms more so early samples are not missed.
pub fn peer_session(zport: u16) -> zenoh::Session {
    let z = session("peer", &format!("tcp/127.0.0.1:{zport}"), &[]).unwrap();
    let t0 = Instant::now();
    while z.info().peers_zid().wait().count() == 0 {
        assert!(t0.elapsed() < Duration::from_secs(20), "companion never came up on zenoh");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    z
}

pub fn track_json(stamp: f64, x: f32) -> Vec<u8> {
    format!(r#"{{"stamp": {stamp}, "frame": "enu", "position": [{x}, 0.0, 2.5], "velocity": [1.0, 0.0, 0.0], "id": 0}}"#).into_bytes()
}

/// One valid target track and one lidar cloud (stamped now).
pub fn put_inputs(z: &zenoh::Session, prefix: &str, k: u64) {
    let now = unix();
    z.put(format!("{prefix}/target/track"), track_json(now, 2.0 + 0.1 * k as f32)).wait().unwrap();
    z.put(format!("{prefix}/lidar/points"), encode_cloud(now, [0.0, 0.0, 2.5], [1.0, 0.0, 0.0, 0.0], &[[3.0, 2.0, 0.0]])).wait().unwrap();
}

/// Publish inputs every 100 ms for `secs`; returns how many of each were sent.
pub fn publish_for(z: &zenoh::Session, prefix: &str, secs: f64) -> u64 {
    let start = Instant::now();
    let mut n = 0u64;
    while start.elapsed() < Duration::from_secs_f64(secs) {
        put_inputs(z, prefix, n);
        n += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    n
}

pub fn signal(child: &Child, sig: &str) {
    let sent = Command::new("kill").args([sig, &child.id().to_string()]).status().unwrap();
    assert!(sent.success());
}

pub fn wait_exit(child: &mut Child, timeout: Duration) -> ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t.elapsed() > timeout {
            let _ = child.kill();
            panic!("companion did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Graceful stop (SIGINT), asserting exit 0.
pub fn stop(mut child: Child) {
    signal(&child, "-INT");
    let s = wait_exit(&mut child, Duration::from_secs(15));
    assert!(s.success(), "exit status {s:?}");
}

/// Kills the child when dropped (a failing assertion must not leave a companion running).
pub struct KillOnDrop(pub Option<Child>);
impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
impl KillOnDrop {
    pub fn take(&mut self) -> Child {
        self.0.take().unwrap()
    }
    pub fn get(&mut self) -> &mut Child {
        self.0.as_mut().unwrap()
    }
}
