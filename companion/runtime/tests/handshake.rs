//! Loopback integration: the companion in-process against the harness's PX4 emulator and a Zenoh
//! publisher session. Proves the offboard handshake order (PX4's OFFBOARD entry rule, 1 s of setpoint
//! stream, met on the first request; the retry after a refusal is offboard.rs's unit test), planning
//! from Zenoh inputs, bad inputs counted while streaming continues, and hold when the inputs go stale.
mod common;

use common::{free_ports, input_session, loopback_config, setup, unix};
use fafp_runtime::codec::cloud::encode_cloud;
use fafp_test_autopilot::{intervals, Emulator, ACCEPTED, CMD_ARM, CMD_SET_MODE, TEMPORARILY_REJECTED};
use fafp_runtime::Companion;
use std::time::{Duration, Instant};
use zenoh::Wait;

fn track(stamp: f64, x: f32) -> Vec<u8> {
    format!(r#"{{"stamp": {stamp}, "frame": "enu", "position": [{x}, 0.0, 2.5], "velocity": [1.0, 0.0, 0.0], "id": 0}}"#).into_bytes()
}

#[test]
fn handshake_follow_bad_inputs_then_stale_hold() {
    let (mav, zport) = free_ports();
    let mut cfg = loopback_config(mav, zport, "test/hs", "direct-chase");
    cfg.offboard.retry_s = 1.0;
    cfg.offboard.stop_hold_s = 0.3;
    let m = setup();
    let planner = fafp_plan::planners::make(&cfg.planner).unwrap();
    let predictor = Box::new(fafp_plan::predictor::ConstantVelocityPredictor::default());
    let comp = Companion::start(cfg, m, planner, predictor).unwrap();
    let peer = Emulator::start(mav).unwrap();

    let z = input_session(zport);

    // Wait until following (≤ 8 s), publishing 10 Hz tracks (target 4 m ahead, moving +x) and clouds.
    let t0 = Instant::now();
    let mut k = 0;
    let publish = |k: usize| {
        let now = unix();
        z.put("test/hs/target/track", track(now, 4.0 + 0.1 * k as f32)).wait().unwrap();
        let cloud = encode_cloud(now, [0.0, 0.0, 2.5], [1.0, 0.0, 0.0, 0.0], &[[3.0, 3.0, 0.0], [3.0, -3.0, 0.0]]);
        z.put("test/hs/lidar/points", cloud).wait().unwrap();
    };
    let follow_at = loop {
        publish(k);
        k += 1;
        std::thread::sleep(Duration::from_millis(100));
        let st = comp.status();
        if st["phase"] == "follow" && st["plan"]["valid"] == true && st["hold_reason"].is_null() {
            break t0.elapsed();
        }
        assert!(t0.elapsed() < Duration::from_secs(12), "never followed: {st:#}");
    };
    // Follow for 1.5 s, injecting one of each bad input; streaming must continue.
    let bad: Vec<(&str, Vec<u8>)> = vec![
        ("target/track", b"{\"stamp\": 1.0, \"frame\"".to_vec()),
        ("target/track", br#"{"stamp": 1.0, "frame": "enu", "position": [NaN, 0, 0], "velocity": [0, 0, 0]}"#.to_vec()),
        ("target/track", br#"{"stamp": 1.0, "frame": "ned", "position": [0, 0, 0], "velocity": [0, 0, 0]}"#.to_vec()),
        ("target/track", track(unix() - 100.0, 0.0)),
        ("lidar/points", b"garbage".to_vec()),
        ("lidar/points", track(unix(), 0.0)),
        ("lidar/points", encode_cloud(unix() + 60.0, [0.0; 3], [1.0, 0.0, 0.0, 0.0], &[[1.0, 0.0, 0.0]])),
        ("lidar/points", encode_cloud(unix(), [0.0; 3], [1.0, 0.0, 0.0, 0.0], &vec![[1.0f32, 2.0, 3.0]; 1_000_000])),
    ];
    let n_bad = bad.len() as u64;
    for (i, (key, bytes)) in bad.into_iter().enumerate() {
        z.put(format!("test/hs/{key}"), bytes).wait().unwrap();
        if i % 2 == 0 {
            publish(k);
            k += 1;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    for _ in 0..8 {
        publish(k);
        k += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    let st = comp.status();
    assert_eq!(st["counters"]["rejected"].as_u64(), Some(n_bad), "{st:#}");
    assert_eq!(st["phase"], "follow", "{st:#}");
    assert!(st["counters"]["replans"].as_u64().unwrap() >= 2, "{st:#}");

    // Inputs stop: within target_stale_s (+ margin) the setpoints stop changing.
    let stop_pub = unix();
    std::thread::sleep(Duration::from_millis(2500));
    let st = comp.status();
    assert!(st["hold_reason"] == "lidar_stale" || st["hold_reason"] == "target_stale", "{st:#}");
    comp.request_stop();
    let summary = comp.join().unwrap();
    let rec = peer.stop().unwrap();

    // --- handshake order, as seen by the autopilot ---
    let first_sp = rec.setpoints[0].t;
    let arm = rec.commands.iter().find(|c| c.1 == CMD_ARM).expect("arm sent").0;
    let modes: Vec<f64> = rec.commands.iter().filter(|c| c.1 == CMD_SET_MODE).map(|c| c.0).collect();
    assert!(arm - first_sp >= 1.0, "setpoints streamed ≥ 1 s before arming ({first_sp} → {arm})");
    assert!(!modes.is_empty() && modes[0] > arm && modes[0] - first_sp >= 1.0, "{modes:?}");
    // PX4 answers a mode request twice: ACCEPTED (received), then the commander's real result; the
    // real one refuses OFFBOARD before 1 s of stream. The first request meets the rule.
    let mode_acks: Vec<u8> = rec.acks.iter().filter(|a| a.1 == CMD_SET_MODE).map(|a| a.2).collect();
    assert_eq!(mode_acks[..2], [ACCEPTED, ACCEPTED], "{:?}", rec.acks);
    assert!(!mode_acks.contains(&TEMPORARILY_REJECTED), "{:?}", rec.acks);
    let offboard = rec.offboard_since.expect("offboard reached");
    assert!(offboard > modes[0], "OFFBOARD only after the request");
    assert!(rec.setpoints.iter().all(|s| s.frame_local_ned() && s.type_mask == 0x0800));
    assert!(rec.heartbeats.iter().all(|h| h.1 == 18 && h.2 == 191), "MAV_TYPE_ONBOARD_CONTROLLER, comp 191");
    assert!(rec.heartbeats.len() >= 3);
    // followed the plan: moved toward the target (+x in ENU = +y in NED) with a velocity feed-forward
    assert!(rec.setpoints.iter().any(|s| s.vel[1] > 0.3), "plan velocity feed-forward seen");
    // streaming never paused for long, bad inputs included
    let gaps = intervals(&rec.setpoints);
    let max_gap = gaps.iter().cloned().fold(0.0, f64::max);
    assert!(max_gap < 0.2, "max setpoint gap {max_gap}");
    // hold: stale inputs → constant position, zero velocity (window ends before request_stop, whose own hold may differ)
    let hold: Vec<_> = rec.setpoints.iter().filter(|s| s.t > stop_pub + 1.3 && s.t < stop_pub + 2.4).collect();
    assert!(hold.len() >= 10, "{}", hold.len());
    assert!(hold.iter().all(|s| s.pos == hold[0].pos && s.vel == [0.0; 3]), "hold setpoints constant");
    eprintln!("follow after {follow_at:?}; status {:#}", summary.status);
}
