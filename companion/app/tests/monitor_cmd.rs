//! `companion monitor` against a running `companion run` (harness's PX4 emulator, inputs from this process):
//! `--json --duration` prints one JSON object per refresh with the status, setpoint and plan it
//! received; `--once` prints the panel and exits 0; with nothing to connect to it exits 1.
//! Loopback only, ~10 s.
mod common;
use common::*;
use fafp_test_autopilot::Emulator;
use serde_json::Value;
use std::process::Command;

#[test]
fn monitor_shows_status_plan_and_setpoint() {
    let (mav, zport) = (free_udp(), free_tcp());
    let mut child = KillOnDrop(Some(spawn_companion(mav, &args(&["--zenoh-listen", &format!("tcp/127.0.0.1:{zport}"), "--prefix", "test/mon"]))));
    let ap = Emulator::start(mav).unwrap();
    let z = peer_session(zport);
    let inputs = std::thread::spawn(move || {
        let n = publish_for(&z, "test/mon", 7.0);
        (z, n)
    });
    let endpoint = format!("tcp/127.0.0.1:{zport}");
    let out = Command::new(bin())
        .args(["monitor", "--connect", &endpoint, "--prefix", "test/mon", "--json", "--duration", "4.5", "--rate", "4"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "monitor failed: {}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<Value> = stdout.lines().map(|l| serde_json::from_str(l).expect("one JSON object per line")).collect();
    assert!(lines.len() >= 15, "~4 Hz for 4.5 s: {} lines", lines.len());
    let last = lines.last().unwrap();
    eprintln!("last monitor line: {last}");
    let st = &last["status"];
    assert!(st["phase"].is_string() && st["mode"].is_string() && st["armed"].is_boolean(), "{st}");
    assert!(st["counters"]["tracks"].as_u64().unwrap() > 0 && st["inputs"]["target_age_s"].is_number(), "{st}");
    let streams = &last["streams"];
    assert!(streams["status"]["received"].as_u64().unwrap() >= 6, "2 Hz status: {streams}");
    assert!(streams["status"]["age_s"].as_f64().unwrap() < 1.0 && streams["status"]["stale"] == false);
    assert!(streams["setpoint"]["received"].as_u64().unwrap() >= 3 && last["setpoint"]["frame"] == "enu", "{last}");
    assert!(streams["plan"]["received"].as_u64().unwrap() >= 1, "{streams}");
    assert!(last["plan"]["poses"].as_u64().unwrap() > 10 && last["plan"]["frame_id"] == "enu", "{}", last["plan"]);

    // --once (text panel): first status, then exit 0.
    let out = Command::new(bin()).args(["monitor", "--connect", &endpoint, "--prefix", "test/mon", "--once"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("phase") && text.contains("counters") && text.contains("streams"), "{text}");

    let (_z, _n) = inputs.join().unwrap();
    stop(child.take());
    let _ = ap.stop();
}

#[test]
fn monitor_without_a_companion_exits_1() {
    let port = free_tcp();
    let out = Command::new(bin()).args(["monitor", "--connect", &format!("tcp/127.0.0.1:{port}"), "--once", "--wait", "1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("error"));
}
