//! `companion run` as a child process: a Zenoh publisher in this (other) process sends tracks and
//! clouds, the harness's PX4 emulator answers on MAVLink; after SIGINT the MCAP log is complete and its
//! per-channel counts match what was sent and received. Loopback only, ~10 s.
mod common;
use common::*;
use fafp_test_autopilot::Emulator;
use fafp_runtime::log_summary::summarize;
use std::process::Command;
use std::time::Duration;
use zenoh::Wait;

#[test]
fn sigint_finalises_log_with_matching_counts() {
    let (mav, zport) = (free_udp(), free_tcp());
    let dir = temp_dir("run");
    let log = dir.join("flight.mcap");
    let mut child = KillOnDrop(Some(spawn_companion(
        mav,
        &args(&["--zenoh-listen", &format!("tcp/127.0.0.1:{zport}"), "--prefix", "test/run", "--home-enu", "-2,0,0", "--log", log.to_str().unwrap()]),
    )));
    let peer = Emulator::start(mav).unwrap();
    let z = peer_session(zport);
    // Count what the companion publishes back (plans, status).
    let plans = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let p2 = plans.clone();
    let _sub = z.declare_subscriber("test/run/plan").callback(move |_| {
        p2.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }).wait().unwrap();

    let sent = publish_for(&z, "test/run", 6.0);
    let (tracks, clouds) = (sent, sent);
    std::thread::sleep(Duration::from_millis(300));
    signal(child.get(), "-INT");
    let status = wait_exit(child.get(), Duration::from_secs(10));
    assert!(status.success(), "exit status {status:?}");
    std::thread::sleep(Duration::from_millis(100));
    let rec = peer.stop().unwrap();

    let s = summarize(&std::fs::read(&log).unwrap()).unwrap();
    eprintln!("{s}");
    assert!(s.complete, "summary section written after SIGINT");
    let n = |t: &str| s.channels.get(t).map(|c| c.count).unwrap_or(0);
    assert_eq!(n("/input/target_track"), tracks);
    assert_eq!(n("/input/lidar"), clouds);
    assert_eq!(n("/setpoint"), rec.setpoints.len() as u64, "every setpoint the peer received is logged");
    assert!(n("/plan") >= 3 && n("/plan") >= plans.load(std::sync::atomic::Ordering::Relaxed), "plans {} / seen {}", n("/plan"), plans.load(std::sync::atomic::Ordering::Relaxed));
    assert!(n("/status") >= 8);
    // PX4's onboard-link rates: LOCAL_POSITION_NED at 30 Hz, HEARTBEAT at 1 Hz, over ~6 s.
    assert!(n("/vehicle/local_position_ned") > 100 && n("/vehicle/heartbeat") >= 4, "{s}");
    assert!(n("/events") >= 5, "phase transitions and commands");
    assert!(rec.offboard_since.is_some());
    // home offset applied: the first hold setpoint is the vehicle's NED origin
    assert!(rec.setpoints[0].pos.iter().all(|c| c.abs() < 1e-3), "{:?}", rec.setpoints[0]);
    for t in ["/input/lidar", "/plan"] {
        assert!(s.declared.contains(&t.to_string()));
    }
    // `companion log summary` prints the same file
    let out = Command::new(bin()).args(["log", "summary", log.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("complete: true"));
    // `companion log replay` plans again on the logged inputs, with the flight's settings, exactly
    // as the flight did.
    let root = root();
    let out = Command::new(bin())
        .args(["log", "replay", log.to_str().unwrap(), "--json", "--planner", "direct-chase", "--home-enu", "-2,0,0"])
        .args(["--config", &format!("{root}/mission_configs/companion.toml"), "--mission", &format!("{root}/mission_configs/id_forest_medium.toml")])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["replans"].as_u64(), Some(n("/plan") + r["logged_failures"].as_u64().unwrap()));
    assert!(r["replans"].as_u64().unwrap() >= 3);
    assert_eq!(r["same_outcome"], r["replans"], "{r}");
    assert_eq!(r["same_plan"].as_u64(), Some(n("/plan")), "{r}");
    let _ = std::fs::remove_dir_all(&dir);
}
