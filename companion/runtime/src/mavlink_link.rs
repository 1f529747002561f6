//! MAVLink transport and the messages we build. On UDP the companion binds the offboard port
//! (`udpin`) and replies to the last sender, as MAVSDK does; on a vehicle it talks to the flight
//! controller's TELEM port over a serial line (`serial:/dev/ttyACM0:921600`, 8N1, no flow control).
//! MAVLink 2 out, any version in. Message builders set
//! every enum/bitflag field explicitly: rust-mavlink's `Default` gives them their *first declared*
//! value (`base_mode = SAFETY_ARMED`, `type_mask = X_IGNORE`, `coordinate_frame = GLOBAL`).
//!
//! **Signing** (`mavlink.signing_key_file`, MAVLink 2 message signing as PX4's `MAV_SIGN_CFG`): every
//! frame we send is signed (SHA-256 over key + frame, 48-bit timestamp, `signing_link_id`); every
//! received frame must be MAVLink 2, signed with the same key and newer than the last one of its
//! (link id, system, component) stream, else it is dropped and counted ([`RxCounts`]) before it can
//! touch the vehicle state. The receive path is one pure function, [`decode_raw`]; [`ingest_bytes`]
//! runs raw bytes through it and [`apply`] (the fuzzing entry point).
use crate::config::MavlinkCfg;
use crate::error::{Result, RuntimeError};
use crate::offboard::Command;
use crate::setpoint::Setpoint;
use crate::frames::{vec_enu_to_ned, yaw_enu_to_ned, Frames};
use crate::link_url::{parse_url, LinkUrl};
use crate::vehicle::VehicleState;
use mavlink::dialects::common::{self as c, MavMessage};
use mavlink::{Connectable, Connection, MavConnection, MavHeader, MavlinkVersion, SerialConfig, UdpConfig, UdpMode};
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavlinkReader, Message, SigningConfig, SigningData};
use mavlink::error::MessageReadError;
use std::io::ErrorKind;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::time::Duration;

/// SET_POSITION_TARGET_LOCAL_NED type_mask: position + velocity + acceleration + yaw used, only
/// yaw rate ignored (bit 11 = 0x0800). Bit 9 (force) clear: the a-fields are accelerations.
pub const TYPE_MASK_PVA_YAW: u16 = 0x0800;

/// MAVLink 2 signing state of one link: the secret key, our link id and the replay-protection
/// timestamps of every incoming stream. `Debug` never shows the key.
pub struct Signing {
    data: SigningData,
}

impl Signing {
    pub fn new(key: [u8; 32], link_id: u8) -> Self {
        // sign_outgoing = true, allow_unsigned = false (we check unsigned frames ourselves, to count them).
        Signing { data: SigningData::from_config(SigningConfig::new(key, link_id, true, false)) }
    }

    /// `msg` as one signed MAVLink 2 frame (timestamp = max(now, last + 1), 10 µs since 2015).
    pub fn sign(&self, header: MavHeader, msg: &MavMessage) -> MAVLinkV2MessageRaw {
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, msg);
        self.data.sign_message(&mut raw);
        raw
    }

    /// True for a signed frame with a valid signature and a timestamp newer than its stream's last.
    pub fn verify(&self, raw: &MAVLinkV2MessageRaw) -> bool {
        raw.incompatibility_flags() & mavlink::consts::v2::IFLAG_SIGNED != 0 && self.data.verify_signature(raw)
    }
}

impl std::fmt::Debug for Signing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Signing { key: <redacted> }")
    }
}

/// Why a received, CRC-valid frame was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RxDrop {
    /// Signing required, frame not signed (or MAVLink 1, which cannot be).
    Unsigned,
    /// Signed, but with another key, a tampered frame, or a replayed / stale timestamp.
    BadSignature,
    /// Known message id whose payload does not decode.
    Undecodable,
}

/// Counts of the receive path ([`Link::rx_counts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RxCounts {
    pub accepted: u64,
    pub unsigned: u64,
    pub bad_signature: u64,
    pub undecodable: u64,
}

impl RxCounts {
    pub fn record(&mut self, d: RxDrop) {
        match d {
            RxDrop::Unsigned => self.unsigned += 1,
            RxDrop::BadSignature => self.bad_signature += 1,
            RxDrop::Undecodable => self.undecodable += 1,
        }
    }
}

/// The receive policy, pure: a CRC-valid raw frame → its header and message, or why it is dropped.
/// Without `signing` every frame of either version is decoded; with it only valid signed MAVLink 2.
pub fn decode_raw(raw: &MAVLinkMessageRaw, signing: Option<&Signing>) -> std::result::Result<(MavHeader, MavMessage), RxDrop> {
    if let Some(s) = signing {
        match raw {
            MAVLinkMessageRaw::V1(_) => return Err(RxDrop::Unsigned),
            MAVLinkMessageRaw::V2(m) if m.incompatibility_flags() & mavlink::consts::v2::IFLAG_SIGNED == 0 => return Err(RxDrop::Unsigned),
            MAVLinkMessageRaw::V2(m) if !s.verify(m) => return Err(RxDrop::BadSignature),
            MAVLinkMessageRaw::V2(_) => {}
        }
    }
    let header = MavHeader { system_id: raw.system_id(), component_id: raw.component_id(), sequence: raw.sequence() };
    MavMessage::parse(raw.version(), raw.message_id(), raw.payload()).map(|m| (header, m)).map_err(|_| RxDrop::Undecodable)
}

/// Raw received bytes (e.g. one UDP datagram) through exactly the receive thread's path: frame
/// search + CRC ([`MavlinkReader`]), [`decode_raw`], [`apply`]. Returns how many messages were
/// applied. Pure (time passed in); the fuzzing entry point for MAVLink ingress.
pub fn ingest_bytes(v: &mut VehicleState, bytes: &[u8], signing: Option<&Signing>, now: f64, counts: &mut RxCounts) -> usize {
    let mut reader = MavlinkReader::new(bytes);
    let mut applied = 0;
    // read_any_raw_message skips invalid candidates itself and errors only at the end of the bytes.
    while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
        match decode_raw(&raw, signing) {
            Ok((h, msg)) => {
                counts.accepted += 1;
                let _ = apply(v, &h, &msg, now);
                applied += 1;
            }
            Err(d) => counts.record(d),
        }
    }
    applied
}

pub struct Link {
    conn: Connection<MavMessage>,
    header: MavHeader,
    signing: Option<Signing>,
    /// Our sequence numbers when we frame (sign) messages ourselves.
    sequence: AtomicU8,
    accepted: AtomicU64,
    unsigned: AtomicU64,
    bad_signature: AtomicU64,
    undecodable: AtomicU64,
    warned_unsigned: AtomicBool,
    warned_bad_signature: AtomicBool,
}

impl Link {
    /// Open the connection; `recv` returns after at most `read_timeout` so loops can stop. Loads the
    /// signing key when `signing_key_file` is set (errors name the field, never show the key).
    pub fn open(cfg: &MavlinkCfg, read_timeout: Duration) -> Result<Self> {
        let signing = cfg.load_signing_key()?.map(|key| Signing::new(key, cfg.signing_link_id));
        let conn = match parse_url(&cfg.url)? {
            LinkUrl::Udp { bind, addr } => {
                let mode = if bind { UdpMode::Udpin } else { UdpMode::Udpout };
                UdpConfig::new(addr, mode).read_timeout(read_timeout).connect::<MavMessage>()
            }
            LinkUrl::Serial { device, baud } => SerialConfig::new(device, baud).timeout(read_timeout).connect::<MavMessage>(),
        };
        let mut conn = conn.map_err(|e| RuntimeError::Mavlink(format!("{}: {e}", cfg.url)))?;
        conn.set_protocol_version(MavlinkVersion::V2);
        conn.set_allow_recv_any_version(true);
        if signing.is_some() {
            eprintln!("companion: MAVLink 2 signing on (link id {}, key from {}); unsigned or badly signed frames are dropped", cfg.signing_link_id, cfg.signing_key_file);
        }
        Ok(Link {
            conn,
            header: MavHeader { system_id: cfg.system_id as _, component_id: cfg.component_id, sequence: 0 },
            signing,
            sequence: AtomicU8::new(0),
            accepted: AtomicU64::new(0),
            unsigned: AtomicU64::new(0),
            bad_signature: AtomicU64::new(0),
            undecodable: AtomicU64::new(0),
            warned_unsigned: AtomicBool::new(false),
            warned_bad_signature: AtomicBool::new(false),
        })
    }

    pub fn signing_enabled(&self) -> bool {
        self.signing.is_some()
    }

    /// Send (dropped silently by `udpin` until the autopilot has spoken: nobody to reply to yet).
    /// Signed when signing is on.
    pub fn send(&self, msg: &MavMessage) -> Result<()> {
        let err = |e: mavlink::error::MessageWriteError| RuntimeError::Mavlink(e.to_string());
        match &self.signing {
            None => self.conn.send(&self.header, msg).map(|_| ()).map_err(err),
            Some(s) => {
                let header = MavHeader { sequence: self.sequence.fetch_add(1, Ordering::Relaxed), ..self.header };
                self.conn.send_raw(&MAVLinkMessageRaw::V2(s.sign(header, msg))).map(|_| ()).map_err(err)
            }
        }
    }

    /// Next message, or `None` on timeout. A frame that does not decode or fails the signing policy is
    /// an `Err(Transient)` (counted by the caller; the kind is counted here, see [`Link::rx_counts`]).
    pub fn recv(&self) -> std::result::Result<Option<(MavHeader, MavMessage)>, RecvError> {
        match self.conn.recv_raw() {
            Ok(raw) => match decode_raw(&raw, self.signing.as_ref()) {
                Ok(m) => {
                    self.accepted.fetch_add(1, Ordering::Relaxed);
                    Ok(Some(m))
                }
                Err(d) => {
                    self.count_drop(d, &raw);
                    Err(RecvError::Transient)
                }
            },
            Err(e) => match classify_recv_error(&e) {
                RecvError::Timeout => Ok(None),
                other => Err(other),
            },
        }
    }

    fn count_drop(&self, d: RxDrop, raw: &MAVLinkMessageRaw) {
        let (counter, warned, what) = match d {
            RxDrop::Unsigned => (&self.unsigned, Some(&self.warned_unsigned), "an unsigned"),
            RxDrop::BadSignature => (&self.bad_signature, Some(&self.warned_bad_signature), "a badly signed (wrong key, tampered or replayed)"),
            RxDrop::Undecodable => (&self.undecodable, None, ""),
        };
        counter.fetch_add(1, Ordering::Relaxed);
        if let Some(w) = warned {
            if !w.swap(true, Ordering::Relaxed) {
                eprintln!(
                    "companion: dropped {what} MAVLink frame (msg id {} from {}/{}): signing is required (mavlink.signing_key_file); further ones only counted",
                    raw.message_id(), raw.system_id(), raw.component_id()
                );
            }
        }
    }

    /// Receive counters: accepted messages and drops by reason.
    pub fn rx_counts(&self) -> RxCounts {
        RxCounts {
            accepted: self.accepted.load(Ordering::Relaxed),
            unsigned: self.unsigned.load(Ordering::Relaxed),
            bad_signature: self.bad_signature.load(Ordering::Relaxed),
            undecodable: self.undecodable.load(Ordering::Relaxed),
        }
    }
}

/// Error policy of the receive loop, decided in one testable place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecvError {
    /// Nothing arrived within the read timeout: poll again.
    Timeout,
    /// A corrupt/unknown frame or a transient socket error (e.g. ICMP port unreachable on UDP): count, go on.
    Transient,
}

pub fn classify_recv_error(e: &MessageReadError) -> RecvError {
    match e {
        MessageReadError::Io(io) if matches!(io.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => RecvError::Timeout,
        _ => RecvError::Transient,
    }
}

/// Companion heartbeat: onboard controller, no autopilot, no mode flags.
pub fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(c::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: c::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: c::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: c::MavModeFlag::empty(),
        system_status: c::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// COMMAND_LONG for an offboard-machine command.
pub fn command(cmd: Command, target_system: u8, target_component: u8) -> MavMessage {
    let (command, p1, p2) = match cmd {
        Command::Arm => (c::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0),
        // param1: MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; param2: PX4 main mode OFFBOARD.
        Command::SetOffboard => (c::MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 6.0),
        Command::Land => (c::MavCmd::MAV_CMD_NAV_LAND, 0.0, 0.0),
    };
    let nan_if_land = if cmd == Command::Land { f32::NAN } else { 0.0 };
    MavMessage::COMMAND_LONG(c::COMMAND_LONG_DATA {
        param1: p1,
        param2: p2,
        param3: 0.0,
        // NAV_LAND: yaw, lat, lon, alt NaN = "current" (PX4 lands where it is).
        param4: nan_if_land,
        param5: nan_if_land,
        param6: nan_if_land,
        param7: nan_if_land,
        command,
        target_system,
        target_component,
        confirmation: 0,
    })
}

/// SET_POSITION_TARGET_LOCAL_NED from a scene-ENU setpoint (MAV_FRAME_LOCAL_NED, type_mask 0x0800).
pub fn setpoint(sp: &Setpoint, frames: &Frames, time_boot_ms: u32, target_system: u8, target_component: u8) -> MavMessage {
    let p = frames.point_enu_to_ned(&sp.position);
    let v = vec_enu_to_ned(&sp.velocity);
    let a = vec_enu_to_ned(&sp.acceleration);
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(c::SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: p.x,
        y: p.y,
        z: p.z,
        vx: v.x,
        vy: v.y,
        vz: v.z,
        afx: a.x,
        afy: a.y,
        afz: a.z,
        yaw: yaw_enu_to_ned(sp.yaw),
        yaw_rate: 0.0,
        type_mask: c::PositionTargetTypemask::from_bits_truncate(TYPE_MASK_PVA_YAW),
        target_system,
        target_component,
        coordinate_frame: c::MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

/// Fold one received message into the vehicle state; returns a JSON record for the flight log
/// (topic, payload) for the message kinds we use.
pub fn apply(v: &mut VehicleState, h: &MavHeader, msg: &MavMessage, now: f64) -> Option<(&'static str, serde_json::Value)> {
    use serde_json::json;
    match msg {
        MavMessage::HEARTBEAT(hb) => {
            // Only the autopilot's heartbeat (not a GCS's or another onboard component's).
            if hb.autopilot == c::MavAutopilot::MAV_AUTOPILOT_INVALID || matches!(hb.mavtype, c::MavType::MAV_TYPE_GCS | c::MavType::MAV_TYPE_ONBOARD_CONTROLLER) {
                return None;
            }
            v.on_heartbeat(h.system_id as u8, h.component_id, hb.custom_mode, hb.base_mode.bits(), now);
            Some(("heartbeat", json!({"stamp": now, "system_id": h.system_id, "component_id": h.component_id, "custom_mode": hb.custom_mode, "base_mode": hb.base_mode.bits(), "armed": v.armed(), "mode": crate::vehicle::px4_mode_name(hb.custom_mode)})))
        }
        MavMessage::LOCAL_POSITION_NED(p) => {
            v.on_local_position(fafp_types::Vec3::new(p.x, p.y, p.z), fafp_types::Vec3::new(p.vx, p.vy, p.vz), now);
            Some(("local_position_ned", json!({"stamp": now, "time_boot_ms": p.time_boot_ms, "x": p.x, "y": p.y, "z": p.z, "vx": p.vx, "vy": p.vy, "vz": p.vz})))
        }
        MavMessage::ATTITUDE(a) => {
            v.on_attitude(a.yaw);
            v.last_rx_at = Some(now);
            Some(("attitude", json!({"stamp": now, "time_boot_ms": a.time_boot_ms, "roll": a.roll, "pitch": a.pitch, "yaw": a.yaw})))
        }
        MavMessage::COMMAND_ACK(a) => {
            v.on_ack(a.command as u16, a.result as u8, now);
            Some(("command_ack", json!({"stamp": now, "command": a.command as u16, "result": a.result as u8})))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setpoint::Source;
    use fafp_types::Vec3;

    #[test]
    fn no_dangerous_defaults() {
        let MavMessage::HEARTBEAT(hb) = heartbeat() else { panic!() };
        assert_eq!(hb.base_mode.bits(), 0, "not armed");
        assert_eq!(hb.mavtype, c::MavType::MAV_TYPE_ONBOARD_CONTROLLER);
        let sp = Setpoint { position: Vec3::new(11.0, 22.0, 3.0), velocity: Vec3::new(1.0, 2.0, 0.5), acceleration: Vec3::new(0.0, 0.0, 1.0), yaw: 0.0, source: Source::Plan };
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) = setpoint(&sp, &Frames::new([10.0, 20.0, 0.0]), 5, 1, 1) else { panic!() };
        assert_eq!(m.coordinate_frame, c::MavFrame::MAV_FRAME_LOCAL_NED);
        assert_eq!(m.type_mask.bits(), 0x0800);
        assert_eq!((m.x, m.y, m.z), (2.0, 1.0, -3.0));
        assert_eq!((m.vx, m.vy, m.vz), (2.0, 1.0, -0.5));
        assert_eq!(m.afz, -1.0);
        assert!((m.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        let MavMessage::COMMAND_LONG(cmd) = command(Command::SetOffboard, 1, 1) else { panic!() };
        assert_eq!((cmd.command, cmd.param1, cmd.param2), (c::MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 6.0));
        let MavMessage::COMMAND_LONG(cmd) = command(Command::Arm, 1, 1) else { panic!() };
        assert_eq!((cmd.command, cmd.param1), (c::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0));
    }

    const KEY: [u8; 32] = [7; 32];

    fn px4_heartbeat(custom_mode: u32) -> MavMessage {
        MavMessage::HEARTBEAT(c::HEARTBEAT_DATA {
            custom_mode,
            mavtype: c::MavType::MAV_TYPE_QUADROTOR,
            autopilot: c::MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: c::MavModeFlag::from_bits_truncate(0x1d),
            system_status: c::MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    fn hdr(seq: u8) -> MavHeader {
        MavHeader { system_id: 1, component_id: 1, sequence: seq }
    }

    fn unsigned_v2(msg: &MavMessage) -> Vec<u8> {
        let mut b = vec![];
        mavlink::write_v2_msg(&mut b, hdr(0), msg).unwrap();
        b
    }

    #[test]
    fn signed_frames_are_accepted_and_unsigned_or_foreign_ones_dropped() {
        let autopilot = Signing::new(KEY, 0);
        let companion = Signing::new(KEY, 0);
        let mut v = VehicleState::default();
        let mut n = RxCounts::default();
        // Signed with the shared key: accepted and folded.
        let good = autopilot.sign(hdr(0), &px4_heartbeat(0x0304_0000)).raw_bytes().to_vec();
        assert_eq!(ingest_bytes(&mut v, &good, Some(&companion), 1.0, &mut n), 1);
        assert_eq!((v.heartbeats, v.custom_mode), (1, 0x0304_0000));
        // The same frame again: replay (timestamp not newer) → bad signature, state untouched.
        assert_eq!(ingest_bytes(&mut v, &good, Some(&companion), 1.1, &mut n), 0);
        // Unsigned MAVLink 2 and MAVLink 1 (cannot be signed): dropped as unsigned.
        let offboard = px4_heartbeat(0x0006_0000);
        assert_eq!(ingest_bytes(&mut v, &unsigned_v2(&offboard), Some(&companion), 1.2, &mut n), 0);
        let mut v1 = vec![];
        mavlink::write_v1_msg(&mut v1, hdr(1), &offboard).unwrap();
        assert_eq!(ingest_bytes(&mut v, &v1, Some(&companion), 1.3, &mut n), 0);
        // Signed with another key, or with a tampered signature: bad signature.
        let other = Signing::new([8; 32], 0).sign(hdr(2), &offboard).raw_bytes().to_vec();
        assert_eq!(ingest_bytes(&mut v, &other, Some(&companion), 1.4, &mut n), 0);
        let mut tampered = autopilot.sign(hdr(3), &offboard).raw_bytes().to_vec();
        *tampered.last_mut().unwrap() ^= 1;
        assert_eq!(ingest_bytes(&mut v, &tampered, Some(&companion), 1.5, &mut n), 0);
        assert_eq!(n, RxCounts { accepted: 1, unsigned: 2, bad_signature: 3, undecodable: 0 });
        assert_eq!((v.heartbeats, v.custom_mode), (1, 0x0304_0000), "nothing dropped reached the state");
        // A fresh signed frame still goes through after all that.
        let next = autopilot.sign(hdr(4), &offboard).raw_bytes().to_vec();
        assert_eq!(ingest_bytes(&mut v, &next, Some(&companion), 1.6, &mut n), 1);
        assert!(v.offboard());
    }

    #[test]
    fn without_signing_every_version_is_accepted() {
        let mut v = VehicleState::default();
        let mut n = RxCounts::default();
        let mut bytes = unsigned_v2(&px4_heartbeat(0x0304_0000));
        mavlink::write_v1_msg(&mut bytes, hdr(1), &px4_heartbeat(0x0304_0000)).unwrap();
        // A signed frame is readable without the key, as rust-mavlink and PX4 without MAV_SIGN_CFG do.
        bytes.extend_from_slice(Signing::new(KEY, 3).sign(hdr(2), &px4_heartbeat(0x0006_0000)).raw_bytes());
        bytes.extend_from_slice(b"\xfd\x09garbage between frames");
        assert_eq!(ingest_bytes(&mut v, &bytes, None, 1.0, &mut n), 3);
        assert_eq!((v.heartbeats, n.accepted), (3, 3));
        assert!(v.offboard());
    }

    #[test]
    fn signed_frame_layout_and_no_key_in_debug() {
        let s = Signing::new([0xab; 32], 5);
        let raw = s.sign(hdr(9), &heartbeat());
        let b = raw.raw_bytes();
        assert_eq!(b[0], 0xfd);
        assert_eq!(b[2] & 1, 1, "IFLAG_SIGNED");
        assert_eq!(b.len(), 10 + b[1] as usize + 2 + 13, "header + payload + crc + signature");
        assert_eq!(raw.signature_link_id(), 5);
        let dbg = format!("{s:?}");
        assert!(!dbg.contains("171") && !dbg.to_lowercase().contains("ab, ab") && dbg.contains("redacted"), "{dbg}");
    }

    #[test]
    fn recv_error_policy() {
        let t = MessageReadError::Io(std::io::Error::from(ErrorKind::WouldBlock));
        assert_eq!(classify_recv_error(&t), RecvError::Timeout);
        let r = MessageReadError::Io(std::io::Error::from(ErrorKind::ConnectionRefused));
        assert_eq!(classify_recv_error(&r), RecvError::Transient);
    }
}
