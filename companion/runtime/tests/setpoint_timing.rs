//! Setpoint timing at the receiving autopilot (the harness's PX4 emulator; the kernel's receive
//! stamps) with the planner replanning back to back (Future-MPC,
//! period 0.05 s so it never idles). The CI-sized check flies 10 s of following with bounds that
//! hold on a busy machine (20 Hz kept: median interval within 1 ms, no gap ≥ 2 periods); the 60 s
//! measurement behind docs/BENCHMARKS.md "Setpoint timing" (p99 ≤ 2 ms) is ignored by default, run it
//! with `cargo test --release -p fafp-runtime --test setpoint_timing -- --ignored --nocapture`
//! (`FAFP_TIMING_S` changes its duration, `FAFP_TIMING_PRIORITY` the streamer's SCHED_FIFO priority,
//! 0 = normal scheduling).
mod common;

use common::{free_ports, input_session, loopback_config, setup, unix};
use fafp_runtime::codec::cloud::encode_cloud;
use fafp_test_autopilot::{intervals, jitter_ms, Emulator};
use fafp_runtime::Companion;
use std::time::{Duration, Instant};
use zenoh::Wait;

#[test]
#[ignore = "60 s measurement; see docs/BENCHMARKS.md"]
fn setpoint_interval_jitter_with_planner_running() {
    let secs: f64 = std::env::var("FAFP_TIMING_S").ok().and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let t = measure(secs);
    assert!(t.p99 <= 2.0, "p99 {:.3} ms > 2 ms", t.p99);
}

#[test]
fn setpoints_keep_20_hz_while_the_planner_runs() {
    let t = measure(10.0);
    assert!(t.p50 <= 1.0, "median |interval − 50 ms| {:.3} ms > 1 ms", t.p50);
    assert!(t.max < 50.0, "a gap of {:.1} ms: a setpoint was skipped", 50.0 + t.max);
}

/// |interval − 50 ms| percentiles (ms) over the following part of one flight.
struct Timing {
    p50: f64,
    p99: f64,
    max: f64,
}

/// Fly `secs` s of following against the emulator and measure the setpoint intervals.
fn measure(secs: f64) -> Timing {
    let (mav, zport) = free_ports();
    let mut cfg = loopback_config(mav, zport, "timing", "future-mpc");
    cfg.planning.period_s = 0.05;
    cfg.offboard.stop_hold_s = 0.0;
    if let Some(p) = std::env::var("FAFP_TIMING_PRIORITY").ok().and_then(|s| s.parse().ok()) {
        cfg.setpoint.realtime_priority = p;
    }
    let m = setup();
    let planner = fafp_plan::planners::make(&cfg.planner).unwrap();
    let comp = Companion::start(cfg, m, planner, Box::new(fafp_plan::predictor::ConstantVelocityPredictor::default())).unwrap();
    let peer = Emulator::start(mav).unwrap();
    let z = input_session(zport);
    // A ring of pillar points around the UAV so the MPC has obstacles to work on.
    let ring: Vec<[f32; 3]> = (0..400).map(|i| {
        let a = i as f32 * 0.0157 * 4.0;
        [5.0 * a.cos(), 5.0 * a.sin(), (i % 10) as f32 * 0.3 - 1.5]
    }).collect();
    let start = Instant::now();
    let mut k = 0;
    let mut measure_from = None;
    while start.elapsed().as_secs_f64() < secs + 8.0 {
        let now = unix();
        let t = format!(r#"{{"stamp": {now}, "frame": "enu", "position": [{}, 1.0, 2.5], "velocity": [1.0, 0.0, 0.0]}}"#, 4.0 + 0.1 * k as f32);
        z.put("timing/target/track", t.into_bytes()).wait().unwrap();
        z.put("timing/lidar/points", encode_cloud(now, [0.0, 0.0, 2.5], [1.0, 0.0, 0.0, 0.0], &ring)).wait().unwrap();
        k += 1;
        if measure_from.is_none() && comp.status()["phase"] == "follow" {
            measure_from = Some(unix());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let st = comp.status();
    comp.request_stop();
    comp.join().unwrap();
    let rec = peer.stop().unwrap();
    let from = measure_from.expect("reached follow");
    let sp: Vec<_> = rec.setpoints.iter().copied().filter(|s| s.t >= from).collect();
    let sp = &sp[..];
    let span = sp.last().unwrap().t - sp[0].t;
    let iv = intervals(sp);
    let (p50, p99, max) = jitter_ms(&iv, 0.05);
    let replans = st["counters"]["replans"].as_u64().unwrap();
    println!(
        "setpoint timing over {span:.1} s following ({} setpoints, {replans} replans, mean replan {:.1} ms, max {:.1} ms): |interval − 50 ms| p50 {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms",
        iv.len(),
        st["plan"]["mean_latency_s"].as_f64().unwrap() * 1e3,
        st["plan"]["max_latency_s"].as_f64().unwrap() * 1e3
    );
    assert!(span > 0.5 * secs, "followed for {span:.1} s only");
    assert!(replans as f64 > span, "planner kept running: {replans} replans");
    Timing { p50, p99, max }
}
