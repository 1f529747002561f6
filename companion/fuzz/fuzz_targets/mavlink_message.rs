//! Structure-aware MAVLink ingress: (message id, payload) past the CRC gate a raw-byte fuzzer rarely
//! passes → `MavMessage::parse` (both versions) → `mavlink_link::apply` into `VehicleState`.
//! Bytes: [flags: bit 7 = MAVLink 1, bit 6 = any id (else one of the ids we use)] [id, 3 bytes LE]
//! [sysid] [compid] [payload...]. Invariant: the folded state stays finite.
#![no_main]
use fafp_runtime::frames::Frames;
use fafp_runtime::mavlink_link::apply;
use fafp_runtime::vehicle::VehicleState;
use libfuzzer_sys::fuzz_target;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

// The ids the companion folds, so most inputs exercise `apply`, plus "any id" for the decoder.
const USED: [u32; 4] = [0, 32, 30, 77]; // HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE, COMMAND_ACK

fuzz_target!(|data: &[u8]| {
    if data.len() < 6 {
        return;
    }
    let version = if data[0] & 0x80 != 0 { MavlinkVersion::V1 } else { MavlinkVersion::V2 };
    let raw_id = u32::from_le_bytes([data[1], data[2], data[3], 0]);
    let id = if data[0] & 0x40 != 0 { raw_id } else { USED[(raw_id % 4) as usize] };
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
});
