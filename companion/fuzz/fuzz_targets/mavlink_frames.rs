//! Raw MAVLink bytes as they arrive on the UDP socket → the companion's receive path
//! (`mavlink_link::ingest_bytes`: frame search + CRC, signing policy, decode, fold into
//! `VehicleState`), without and with signing required. Invariants: with signing nothing unsigned is
//! applied (a fuzzer cannot forge SHA-256), and the folded state stays finite.
#![no_main]
use fafp_runtime::frames::Frames;
use fafp_runtime::mavlink_link::{ingest_bytes, RxCounts, Signing};
use fafp_runtime::vehicle::VehicleState;
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn signing() -> &'static Signing {
    static S: OnceLock<Signing> = OnceLock::new();
    S.get_or_init(|| Signing::new([0x42; 32], 0))
}

fuzz_target!(|data: &[u8]| {
    let frames = Frames::new([1.0, 2.0, 0.0]);
    let mut v = VehicleState::default();
    let mut n = RxCounts::default();
    let applied = ingest_bytes(&mut v, data, None, 1.0, &mut n);
    assert_eq!(applied as u64, n.accepted);
    check(&v, &frames);

    let mut vs = VehicleState::default();
    let mut ns = RxCounts::default();
    let applied = ingest_bytes(&mut vs, data, Some(signing()), 1.0, &mut ns);
    assert_eq!(applied, 0, "an unsigned / forged frame got through the signing policy");
    assert_eq!(vs, VehicleState::default());
});

fn check(v: &VehicleState, frames: &Frames) {
    if let Some((p, vel, yaw)) = v.enu(frames) {
        assert!(p.iter().chain(vel.iter()).all(|x| x.is_finite()), "non-finite vehicle state");
        assert!(yaw.is_none_or(|y| y.is_finite()));
    }
    let _ = fafp_runtime::vehicle::px4_mode_name(v.custom_mode);
    let _ = (v.armed(), v.offboard(), v.heartbeat_fresh(2.0, 3.0));
}
