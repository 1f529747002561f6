//! What the companion knows about the vehicle, folded from MAVLink messages (pure: time passed in).
use crate::frames::{vec_ned_to_enu, yaw_ned_to_enu, Frames};
use fafp_types::Vec3;

/// PX4 main mode OFFBOARD in `custom_mode` bits 16..24.
pub const PX4_MAIN_OFFBOARD: u32 = 6;
/// PX4 AUTO main mode (4) and its LAND sub-mode (6, bits 24..32).
pub const PX4_MAIN_AUTO: u32 = 4;
pub const PX4_SUB_AUTO_LAND: u32 = 6;
/// MAV_MODE_FLAG_SAFETY_ARMED.
pub const ARMED_FLAG: u8 = 0x80;

pub fn px4_main_mode(custom_mode: u32) -> u32 {
    (custom_mode >> 16) & 0xff
}

pub fn px4_sub_mode(custom_mode: u32) -> u32 {
    (custom_mode >> 24) & 0xff
}

pub fn is_offboard(custom_mode: u32) -> bool {
    px4_main_mode(custom_mode) == PX4_MAIN_OFFBOARD
}

/// Human name of a PX4 custom mode (status/monitoring only).
pub fn px4_mode_name(custom_mode: u32) -> String {
    let sub = px4_sub_mode(custom_mode);
    match px4_main_mode(custom_mode) {
        1 => "MANUAL".into(),
        2 => "ALTCTL".into(),
        3 => "POSCTL".into(),
        4 => match sub {
            1 => "AUTO.READY".into(),
            2 => "AUTO.TAKEOFF".into(),
            3 => "AUTO.LOITER".into(),
            4 => "AUTO.MISSION".into(),
            5 => "AUTO.RTL".into(),
            6 => "AUTO.LAND".into(),
            _ => format!("AUTO.{sub}"),
        },
        5 => "ACRO".into(),
        6 => "OFFBOARD".into(),
        7 => "STABILIZED".into(),
        m => format!("MODE_{m}"),
    }
}

/// The last COMMAND_ACK heard.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ack {
    pub command: u16,
    /// MAV_RESULT (0 accepted, 1 temporarily rejected, 2 denied, 3 unsupported, 4 failed, 5 in progress).
    pub result: u8,
    pub at: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleState {
    /// Autopilot system/component (from its heartbeat).
    pub system_id: u8,
    pub component_id: u8,
    pub heartbeat_at: Option<f64>,
    pub custom_mode: u32,
    pub base_mode: u8,
    /// Local NED position/velocity and when received.
    pub position_ned: Option<Vec3>,
    pub velocity_ned: Vec3,
    pub position_at: Option<f64>,
    /// NED yaw (rad) from ATTITUDE.
    pub yaw_ned: Option<f32>,
    pub last_ack: Option<Ack>,
    pub heartbeats: u64,
    /// When anything was last heard from the autopilot (heartbeat, position, attitude, ack).
    pub last_rx_at: Option<f64>,
}

impl VehicleState {
    pub fn armed(&self) -> bool {
        self.base_mode & ARMED_FLAG != 0
    }

    pub fn heartbeat_fresh(&self, now: f64, timeout: f64) -> bool {
        self.heartbeat_at.is_some_and(|t| now - t <= timeout)
    }

    /// Something arrived from the autopilot within `timeout` (s).
    pub fn link_fresh(&self, now: f64, timeout: f64) -> bool {
        self.last_rx_at.is_some_and(|t| now - t <= timeout)
    }

    pub fn offboard(&self) -> bool {
        is_offboard(self.custom_mode)
    }

    pub fn on_heartbeat(&mut self, sys: u8, comp: u8, custom_mode: u32, base_mode: u8, now: f64) {
        self.system_id = sys;
        self.component_id = comp;
        self.custom_mode = custom_mode;
        self.base_mode = base_mode;
        self.heartbeat_at = Some(now);
        self.heartbeats += 1;
        self.last_rx_at = Some(now);
    }

    /// LOCAL_POSITION_NED; non-finite values are ignored (kept: the previous estimate).
    pub fn on_local_position(&mut self, p: Vec3, v: Vec3, now: f64) {
        if p.iter().chain(v.iter()).all(|x| x.is_finite()) {
            self.position_ned = Some(p);
            self.velocity_ned = v;
            self.position_at = Some(now);
        }
        self.last_rx_at = Some(now);
    }

    pub fn on_attitude(&mut self, yaw: f32) {
        if yaw.is_finite() {
            self.yaw_ned = Some(yaw);
        }
    }

    pub fn on_ack(&mut self, command: u16, result: u8, now: f64) {
        self.last_ack = Some(Ack { command, result, at: now });
        self.last_rx_at = Some(now);
    }

    /// Position (scene ENU), velocity (ENU) and yaw (ENU) if a position is known.
    pub fn enu(&self, frames: &Frames) -> Option<(Vec3, Vec3, Option<f32>)> {
        let p = self.position_ned?;
        Some((frames.point_ned_to_enu(&p), vec_ned_to_enu(&self.velocity_ned), self.yaw_ned.map(yaw_ned_to_enu)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_modes_from_custom_mode() {
        assert!(is_offboard(0x0006_0000));
        assert!(!is_offboard(0x0304_0000));
        assert_eq!(px4_mode_name(0x0304_0000), "AUTO.LOITER");
        assert_eq!(px4_mode_name(0x0604_0000), "AUTO.LAND");
        assert_eq!(px4_mode_name(0x0003_0000), "POSCTL");
    }

    #[test]
    fn folds_messages_and_ignores_nan() {
        let mut v = VehicleState::default();
        v.on_heartbeat(1, 1, 0x0006_0000, 0x80 | 0x1d, 5.0);
        assert!(v.armed() && v.offboard() && v.heartbeat_fresh(6.0, 3.0) && !v.heartbeat_fresh(9.0, 3.0));
        v.on_local_position(Vec3::new(1.0, 2.0, -3.0), Vec3::zeros(), 5.0);
        v.on_local_position(Vec3::new(f32::NAN, 2.0, -3.0), Vec3::zeros(), 5.1);
        let (p, _, _) = v.enu(&Frames::new([10.0, 0.0, 0.0])).unwrap();
        assert!((p - Vec3::new(12.0, 1.0, 3.0)).norm() < 1e-6);
    }
}
