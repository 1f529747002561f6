//! The bodies of the cargo-fuzz targets in `companion/fuzz/fuzz_targets/`: one function per target,
//! decoding the bytes the way the companion does and checking the invariants the code downstream
//! relies on. Each function returns normally for any input (rejecting it is fine) and panics only when
//! an invariant is violated (or the decoder itself panics).
//!
//! Two callers: the libFuzzer targets (`companion/fuzz`, nightly, `scripts/fuzz`) are one-liners
//! calling these, and `tests/corpus_replay.rs` replays the committed seeds and crash artifacts plus a
//! deterministic seeded mutation smoke run in the ordinary `cargo test --release --workspace`
//! (docs/RELIABILITY.md, "CI: corpus replay + seeded mutation smoke").
use fafp_bench::mission::Mission;
use fafp_runtime::codec::cloud::decode_cloud;
use fafp_runtime::codec::track::decode_track;
use fafp_runtime::config::{parse_signing_key, CompanionConfig};
use fafp_runtime::frames::Frames;
use fafp_runtime::mavlink_link::{apply, ingest_bytes, RxCounts, Signing};
use fafp_runtime::vehicle::VehicleState;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};
use std::sync::OnceLock;

pub mod mutate;

/// Every target: (name = the cargo-fuzz target and its `corpus/<name>/` directory, check function).
pub const TARGETS: [(&str, fn(&[u8])); 6] = [
    ("track_json", track_json),
    ("point_cloud", point_cloud),
    ("mavlink_frames", mavlink_frames),
    ("mavlink_message", mavlink_message),
    ("mission_toml", mission_toml),
    ("runtime_config", runtime_config),
];

/// `<prefix>/target/track` JSON from Zenoh → `codec::track::decode_track`. Invariant: an accepted
/// observation is finite (what the planner relies on).
pub fn track_json(data: &[u8]) {
    if let Ok(t) = decode_track(data) {
        assert!(t.stamp.is_finite(), "accepted non-finite stamp");
        assert!(t.position.iter().chain(t.velocity.iter()).all(|x| x.is_finite()), "accepted non-finite vector");
    }
}

/// `<prefix>/lidar/points` protobuf `foxglove.PointCloud` from Zenoh → `codec::cloud::decode_cloud`,
/// with the default point limit and a tiny one (the size checks). Invariants: accepted clouds hold only
/// finite world points, never more than the limit, and the dropped count adds up.
pub fn point_cloud(data: &[u8]) {
    for max_points in [200_000usize, 3] {
        if let Ok(c) = decode_cloud(data, max_points) {
            assert!(c.points.len() + c.dropped_non_finite <= max_points, "more points than the limit");
            assert!(c.points.iter().all(|p| p.iter().all(|x| x.is_finite())), "non-finite world point");
            assert!(c.sensor.iter().all(|x| x.is_finite()), "non-finite sensor pose");
            assert!(c.stamp.is_finite() && c.stamp >= 0.0);
        }
    }
}

/// The key `mavlink_frames` requires when signing is on. The seeds' signed frames use another key,
/// and a fuzzer cannot forge SHA-256, so nothing may get through with it.
fn signing() -> &'static Signing {
    static S: OnceLock<Signing> = OnceLock::new();
    S.get_or_init(|| Signing::new([0x42; 32], 0))
}

/// Raw MAVLink bytes as they arrive on the UDP socket → the companion's receive path
/// (`mavlink_link::ingest_bytes`: frame search + CRC, signing policy, decode, fold into
/// `VehicleState`), without and with signing required. Invariants: with signing nothing unsigned is
/// applied, and the folded state stays finite.
pub fn mavlink_frames(data: &[u8]) {
    let frames = Frames::new([1.0, 2.0, 0.0]);
    let mut v = VehicleState::default();
    let mut n = RxCounts::default();
    let applied = ingest_bytes(&mut v, data, None, 1.0, &mut n);
    assert_eq!(applied as u64, n.accepted);
    check_vehicle(&v, &frames);

    let mut vs = VehicleState::default();
    let mut ns = RxCounts::default();
    let applied = ingest_bytes(&mut vs, data, Some(signing()), 1.0, &mut ns);
    assert_eq!(applied, 0, "an unsigned / forged frame got through the signing policy");
    assert_eq!(vs, VehicleState::default());
}

fn check_vehicle(v: &VehicleState, frames: &Frames) {
    if let Some((p, vel, yaw)) = v.enu(frames) {
        assert!(p.iter().chain(vel.iter()).all(|x| x.is_finite()), "non-finite vehicle state");
        assert!(yaw.is_none_or(|y| y.is_finite()));
    }
    let _ = fafp_runtime::vehicle::px4_mode_name(v.custom_mode);
    let _ = (v.armed(), v.offboard(), v.heartbeat_fresh(2.0, 3.0));
}

/// The message ids `mavlink_message` maps most inputs to (the ones the companion folds):
/// HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE, COMMAND_ACK.
pub const MAVLINK_USED_IDS: [u32; 4] = [0, 32, 30, 77];

/// Structure-aware MAVLink ingress: (message id, payload) past the CRC gate a raw-byte fuzzer rarely
/// passes → `MavMessage::parse` (both versions) → `mavlink_link::apply` into `VehicleState`.
/// Bytes: `[flags: bit 7 = MAVLink 1, bit 6 = any id (else one of MAVLINK_USED_IDS)] [id, 3 bytes LE]
/// [sysid] [compid] [payload...]`. Invariant: the folded state stays finite.
pub fn mavlink_message(data: &[u8]) {
    if data.len() < 6 {
        return;
    }
    let version = if data[0] & 0x80 != 0 { MavlinkVersion::V1 } else { MavlinkVersion::V2 };
    let raw_id = u32::from_le_bytes([data[1], data[2], data[3], 0]);
    let id = if data[0] & 0x40 != 0 { raw_id } else { MAVLINK_USED_IDS[(raw_id % 4) as usize] };
    let header = MavHeader { system_id: data[4] as u32, component_id: data[5], sequence: 0 };
    let payload = &data[6..];
    let Ok(msg) = MavMessage::parse(version, id, payload) else { return };
    let mut v = VehicleState::default();
    let rec = apply(&mut v, &header, &msg, 1.0);
    if let Some((_, json)) = rec {
        let _ = json.to_string();
    }
    if let Some((p, vel, _)) = v.enu(&Frames::new([0.0, 0.0, 0.0])) {
        assert!(p.iter().chain(vel.iter()).all(|x| x.is_finite()), "non-finite vehicle state");
    }
    // Re-serialise what we decoded: the builders' side of the same message types.
    let mut buf = [0u8; 280];
    let _ = msg.ser(MavlinkVersion::V2, &mut buf);
}

/// Mission TOML (`fafp_bench::mission::Mission::from_toml`, what `companion run --mission` and
/// `companion scene` read). Invariants: an accepted mission validates again and survives a TOML round
/// trip unchanged.
pub fn mission_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(m) = Mission::from_toml(text) {
        m.validate().expect("accepted mission fails its own validation");
        let again = toml::to_string(&m).expect("accepted mission serialises");
        let back = Mission::from_toml(&again).expect("serialised mission parses");
        assert_eq!(back, m, "mission changed in a TOML round trip");
    }
}

/// `companion run --config` TOML (`CompanionConfig::from_toml`) and the MAVLink signing key file
/// parser. Invariants: an accepted config validates again and survives a TOML round trip unchanged;
/// an accepted key file is exactly 64 hex characters after trimming.
pub fn runtime_config(data: &[u8]) {
    if let Ok(k) = parse_signing_key(data) {
        let t = std::str::from_utf8(data).unwrap().trim_matches(|c: char| c.is_ascii_whitespace());
        assert_eq!(t.len(), 64);
        let hex: String = k.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, t.to_ascii_lowercase());
    }
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(c) = CompanionConfig::from_toml(text) {
        c.validate().expect("accepted config fails its own validation");
        let again = toml::to_string(&c).expect("accepted config serialises");
        let back = CompanionConfig::from_toml(&again).expect("serialised config parses");
        assert_eq!(back, c, "config changed in a TOML round trip");
    }
}
