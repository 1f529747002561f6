//! MAVLink transport and the messages we build. The companion binds the offboard port (`udpin`) and
//! replies to the last sender, as MAVSDK does; MAVLink 2 out, any version in. Message builders set
//! every enum/bitflag field explicitly: rust-mavlink's `Default` gives them their *first declared*
//! value (`base_mode = SAFETY_ARMED`, `type_mask = X_IGNORE`, `coordinate_frame = GLOBAL`).
use crate::config::MavlinkCfg;
use crate::error::{Result, RuntimeError};
use crate::offboard::Command;
use crate::setpoint::Setpoint;
use crate::frames::{vec_enu_to_ned, yaw_enu_to_ned, Frames};
use crate::vehicle::VehicleState;
use mavlink::dialects::common::{self as c, MavMessage};
use mavlink::{Connectable, Connection, MavConnection, MavHeader, MavlinkVersion, UdpConfig, UdpMode};
use mavlink::error::MessageReadError;
use std::io::ErrorKind;
use std::time::Duration;

/// SET_POSITION_TARGET_LOCAL_NED type_mask: position + velocity + acceleration + yaw used, only
/// yaw rate ignored (bit 11 = 0x0800). Bit 9 (force) clear: the a-fields are accelerations.
pub const TYPE_MASK_PVA_YAW: u16 = 0x0800;

/// Parse `udpin:HOST:PORT` / `udpout:HOST:PORT`.
pub fn parse_url(url: &str) -> Result<(UdpMode, String)> {
    let bad = || RuntimeError::Mavlink(format!("`{url}`: expected udpin:HOST:PORT or udpout:HOST:PORT"));
    let (scheme, addr) = url.split_once(':').ok_or_else(bad)?;
    let mode = match scheme {
        "udpin" => UdpMode::Udpin,
        "udpout" => UdpMode::Udpout,
        _ => return Err(bad()),
    };
    let (host, port) = addr.rsplit_once(':').ok_or_else(bad)?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(bad());
    }
    Ok((mode, addr.to_string()))
}

pub struct Link {
    conn: Connection<MavMessage>,
    header: MavHeader,
}

impl Link {
    /// Open the connection; `recv` returns after at most `read_timeout` so loops can stop.
    pub fn open(cfg: &MavlinkCfg, read_timeout: Duration) -> Result<Self> {
        let (mode, addr) = parse_url(&cfg.url)?;
        let mut conn = UdpConfig::new(addr, mode)
            .read_timeout(read_timeout)
            .connect::<MavMessage>()
            .map_err(|e| RuntimeError::Mavlink(format!("{}: {e}", cfg.url)))?;
        conn.set_protocol_version(MavlinkVersion::V2);
        conn.set_allow_recv_any_version(true);
        Ok(Link { conn, header: MavHeader { system_id: cfg.system_id as _, component_id: cfg.component_id, sequence: 0 } })
    }

    /// Send (dropped silently by `udpin` until the autopilot has spoken: nobody to reply to yet).
    pub fn send(&self, msg: &MavMessage) -> Result<()> {
        self.conn.send(&self.header, msg).map(|_| ()).map_err(|e| RuntimeError::Mavlink(e.to_string()))
    }

    /// Next message, or `None` on timeout / a frame that does not parse (counted by the caller).
    pub fn recv(&self) -> std::result::Result<Option<(MavHeader, MavMessage)>, RecvError> {
        match self.conn.recv() {
            Ok(m) => Ok(Some(m)),
            Err(e) => match classify_recv_error(&e) {
                RecvError::Timeout => Ok(None),
                other => Err(other),
            },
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
            v.on_local_position(fafp_core::Vec3::new(p.x, p.y, p.z), fafp_core::Vec3::new(p.vx, p.vy, p.vz), now);
            Some(("local_position_ned", json!({"stamp": now, "time_boot_ms": p.time_boot_ms, "x": p.x, "y": p.y, "z": p.z, "vx": p.vx, "vy": p.vy, "vz": p.vz})))
        }
        MavMessage::ATTITUDE(a) => {
            v.on_attitude(a.yaw);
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
    use fafp_core::Vec3;

    #[test]
    fn urls() {
        assert!(parse_url("udpin:0.0.0.0:14540").is_ok());
        assert!(parse_url("udpout:127.0.0.1:14580").is_ok());
        assert!(parse_url("tcpin:0.0.0.0:1").is_err());
        assert!(parse_url("udpin:0.0.0.0").is_err());
        assert!(parse_url("udpin::5").is_err());
    }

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

    #[test]
    fn recv_error_policy() {
        let t = MessageReadError::Io(std::io::Error::from(ErrorKind::WouldBlock));
        assert_eq!(classify_recv_error(&t), RecvError::Timeout);
        let r = MessageReadError::Io(std::io::Error::from(ErrorKind::ConnectionRefused));
        assert_eq!(classify_recv_error(&r), RecvError::Transient);
    }
}
