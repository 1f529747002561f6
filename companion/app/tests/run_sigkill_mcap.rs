//! Crash-safe flight log: `companion run` (harness's PX4 emulator on MAVLink, inputs from this process over
//! Zenoh) is SIGKILLed mid-flight; the MCAP left on disk has no summary/footer but a streaming
//! reader recovers every message up to the last chunk flush, which is at most `log.flush_s`
//! (0.5 s) + scheduling slack before the kill (the requirement: ≤ 1 s lost). Loopback only, ~8 s.
mod common;
use common::*;
use fafp_test_autopilot::Emulator;
use fafp_runtime::log_summary::summarize;
use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

#[test]
fn sigkill_leaves_a_log_readable_up_to_the_last_flush() {
    let (mav, zport) = (free_udp(), free_tcp());
    let dir = temp_dir("kill");
    let log = dir.join("flight.mcap");
    let mut child = KillOnDrop(Some(spawn_companion(
        mav,
        &args(&["--zenoh-listen", &format!("tcp/127.0.0.1:{zport}"), "--prefix", "test/kill", "--log", log.to_str().unwrap()]),
    )));
    let peer = Emulator::start(mav).unwrap();
    let z = peer_session(zport);
    // Several seconds of flight with inputs at 10 Hz, then SIGKILL while they still flow, at a
    // varying phase of the 0.5 s flush cycle (the worst case is just before a flush).
    let sent = publish_for(&z, "test/kill", 4.0 + unix().fract() * 0.5);
    let t_kill = unix();
    child.get().kill().unwrap(); // SIGKILL: no handler, no finish()
    let status = wait_exit(child.get(), Duration::from_secs(5));
    assert!(!status.success(), "killed, not exited: {status:?}");
    let _ = peer.stop();

    let bytes = std::fs::read(&log).unwrap();
    // No footer: the standard indexed reader refuses the file…
    assert!(mcap::Summary::read(&bytes).ok().flatten().is_none(), "an unfinished file has no summary");
    // …the linear reader yields every message of the complete chunks, then reports the cut tail.
    let mut per_topic: BTreeMap<String, Vec<(u64, u32)>> = BTreeMap::new();
    let mut tail_error = None;
    for m in mcap::MessageStream::new(&bytes).expect("magic + header readable") {
        match m {
            Ok(m) => per_topic.entry(m.channel.topic.clone()).or_default().push((m.log_time, m.sequence)),
            Err(e) => {
                tail_error = Some(e.to_string());
                break;
            }
        }
    }
    let last = per_topic.values().flatten().map(|(t, _)| *t).max().expect("messages recovered") as f64 * 1e-9;
    let lost = t_kill - last;
    let counts: BTreeMap<&str, usize> = per_topic.iter().map(|(k, v)| (k.as_str(), v.len())).collect();
    eprintln!("SIGKILL: {} bytes, newest message {lost:.3} s before the kill, tail: {tail_error:?}, counts {counts:?}", bytes.len());
    assert!(lost <= 1.0, "lost {lost:.3} s of log (> 1 s)");
    assert!(lost >= 0.0);
    // Nothing is missing before the cut: per-channel sequences are 1..=n without gaps.
    for (topic, v) in &per_topic {
        for (i, (_, seq)) in v.iter().enumerate() {
            assert_eq!(*seq as usize, i + 1, "{topic}: gap in the recovered messages");
        }
    }
    let n = |t: &str| counts.get(t).copied().unwrap_or(0) as u64;
    // Inputs at 10 Hz: all but (at most) the last second's are there.
    assert!(n("/input/target_track") + 10 >= sent && n("/input/target_track") <= sent, "tracks {} of {sent}", n("/input/target_track"));
    assert!(n("/setpoint") > 40 && n("/status") >= 6 && n("/vehicle/heartbeat") >= 3, "{counts:?}");
    // The crate's own summary (and `companion log summary`) read it as incomplete.
    let s = summarize(&bytes).unwrap();
    assert!(!s.complete && s.messages as usize == counts.values().sum::<usize>());
    let out = Command::new(bin()).args(["log", "summary", log.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success() && String::from_utf8_lossy(&out.stdout).contains("complete: false"));
    let _ = std::fs::remove_dir_all(&dir);
}
