//! `companion run` as a child process: a Zenoh publisher in this (other) process sends tracks and
//! clouds, the fake PX4 peer answers on MAVLink; after SIGINT the MCAP log is complete and its
//! per-channel counts match what was sent and received. Loopback only, ~10 s.
use fafp_runtime::codec::cloud::encode_cloud;
use fafp_runtime::fake_autopilot::{FakeAutopilot, FakeOptions};
use fafp_runtime::log_summary::summarize;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use zenoh::Wait;

fn free_udp() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}
fn free_tcp() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}
fn unix() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64()
}

#[test]
fn sigint_finalises_log_with_matching_counts() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let (mav, zport) = (free_udp(), free_tcp());
    let dir = std::env::temp_dir().join(format!("fafp-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("flight.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_companion"))
        .args(["run", "--config", &format!("{root}/mission_configs/companion.toml"), "--mission", &format!("{root}/mission_configs/id_forest_medium.toml")])
        .args(["--mavlink", &format!("udpin:127.0.0.1:{mav}"), "--zenoh-listen", &format!("tcp/127.0.0.1:{zport}")])
        .args(["--prefix", "test/run", "--home-enu", "-2,0,0", "--planner", "direct-chase", "--log", log.to_str().unwrap()])
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn companion");
    let peer = FakeAutopilot::start(FakeOptions::new(mav)).unwrap();

    let mut zc = zenoh::Config::default();
    zc.insert_json5("mode", r#""peer""#).unwrap();
    zc.insert_json5("scouting/multicast/enabled", "false").unwrap();
    zc.insert_json5("connect/endpoints", &format!(r#"["tcp/127.0.0.1:{zport}"]"#)).unwrap();
    let z = zenoh::open(zc).wait().unwrap();
    // Count what the companion publishes back (plans, status).
    let plans = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let p2 = plans.clone();
    let _sub = z.declare_subscriber("test/run/plan").callback(move |_| {
        p2.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }).wait().unwrap();
    // Wait for the session to connect (the companion may still be starting).
    let t0 = Instant::now();
    while z.info().peers_zid().wait().count() == 0 {
        assert!(t0.elapsed() < Duration::from_secs(20), "companion never came up on zenoh");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));

    let (mut tracks, mut clouds) = (0u64, 0u64);
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(6) {
        let now = unix();
        let x = 2.0 + now.fract() as f32 * 0.0 + 0.1 * tracks as f32;
        let t = format!(r#"{{"stamp": {now}, "frame": "enu", "position": [{x}, 0.0, 2.5], "velocity": [1.0, 0.0, 0.0], "id": 0}}"#);
        z.put("test/run/target/track", t.into_bytes()).wait().unwrap();
        tracks += 1;
        z.put("test/run/lidar/points", encode_cloud(now, [0.0, 0.0, 2.5], [1.0, 0.0, 0.0, 0.0], &[[3.0, 2.0, 0.0]])).wait().unwrap();
        clouds += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(300));
    let sent = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(sent.success());
    let t_kill = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(t_kill.elapsed() < Duration::from_secs(10), "companion did not exit after SIGINT");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "exit status {status:?}");
    std::thread::sleep(Duration::from_millis(100));
    let rec = peer.stop();

    let s = summarize(&std::fs::read(&log).unwrap()).unwrap();
    eprintln!("{s}");
    assert!(s.complete, "summary section written after SIGINT");
    let n = |t: &str| s.channels.get(t).map(|c| c.count).unwrap_or(0);
    assert_eq!(n("/input/target_track"), tracks);
    assert_eq!(n("/input/lidar"), clouds);
    assert_eq!(n("/setpoint"), rec.setpoints.len() as u64, "every setpoint the peer received is logged");
    assert!(n("/plan") >= 3 && n("/plan") >= plans.load(std::sync::atomic::Ordering::Relaxed), "plans {} / seen {}", n("/plan"), plans.load(std::sync::atomic::Ordering::Relaxed));
    assert!(n("/status") >= 8);
    assert!(n("/vehicle/local_position_ned") > 100 && n("/vehicle/heartbeat") > 10);
    assert!(n("/events") >= 5, "phase transitions and commands");
    assert!(rec.offboard_since.is_some());
    // home offset applied: the first hold setpoint is the vehicle's NED origin
    assert!(rec.setpoints[0].pos.iter().all(|c| c.abs() < 1e-3), "{:?}", rec.setpoints[0]);
    for t in ["/input/lidar", "/plan"] {
        assert!(s.declared.contains(&t.to_string()));
    }
    // `companion log summary` prints the same file
    let out = Command::new(env!("CARGO_BIN_EXE_companion")).args(["log", "summary", log.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("complete: true"));
    let _ = std::fs::remove_dir_all(&dir);
}
