//! `<prefix>/plan`: the current trajectory as protobuf `foxglove.PosesInFrame` in frame `enu`
//! (one pose per waypoint, `timestamp` = time of the first waypoint, waypoints Δt apart; each pose
//! faces along the path).
use crate::codec::cloud::split_stamp;
use crate::timed_plan::TimedPlan;
use foxglove::messages::{Pose, PosesInFrame, Quaternion, Timestamp, Vector3};
use prost::Message;

pub fn encode_plan(plan: &TimedPlan) -> Vec<u8> {
    let n = plan.points.len();
    let mut yaw = 0.0f64;
    let poses = (0..n)
        .map(|k| {
            let p = plan.points[k];
            let q = plan.points[(k + 1).min(n - 1)];
            let d = q - plan.points[k.saturating_sub(usize::from(k + 1 >= n))];
            if d.x.hypot(d.y) > 1e-3 {
                yaw = (d.y as f64).atan2(d.x as f64);
            }
            Pose {
                position: Some(Vector3 { x: p.x as f64, y: p.y as f64, z: p.z as f64 }),
                orientation: Some(Quaternion { x: 0.0, y: 0.0, z: (yaw / 2.0).sin(), w: (yaw / 2.0).cos() }),
            }
        })
        .collect();
    let (sec, nsec) = split_stamp(plan.t0);
    PosesInFrame { timestamp: Some(Timestamp::new(sec, nsec)), frame_id: "enu".into(), poses }.encode_to_vec()
}

/// A decoded `<prefix>/plan` (for monitors): time of the first pose (Unix s) and the positions.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanView {
    pub t0: f64,
    pub frame_id: String,
    pub positions: Vec<[f64; 3]>,
}

pub fn decode_plan(bytes: &[u8]) -> Option<PlanView> {
    let m = PosesInFrame::decode(bytes).ok()?;
    let t0 = m.timestamp.map(|t| t.sec() as f64 + t.nsec() as f64 * 1e-9)?;
    let positions = m.poses.iter().map(|p| p.position.map(|v| [v.x, v.y, v.z]).unwrap_or([f64::NAN; 3])).collect();
    Some(PlanView { t0, frame_id: m.frame_id, positions })
}

#[cfg(test)]
mod tests {
    use super::*;
    use fafp_types::Vec3;

    #[test]
    fn plan_roundtrip() {
        let plan = TimedPlan { seq: 3, t0: 1000.5, dt: 0.2, points: vec![Vec3::new(0.0, 0.0, 2.0), Vec3::new(0.0, 1.0, 2.0), Vec3::new(0.0, 2.0, 2.0)], latency_s: 0.1 };
        let m = PosesInFrame::decode(encode_plan(&plan).as_slice()).unwrap();
        assert_eq!(m.frame_id, "enu");
        assert_eq!(m.poses.len(), 3);
        assert_eq!(m.poses[2].position.unwrap().y, 2.0);
        let q = m.poses[0].orientation.unwrap();
        assert!((q.z - std::f64::consts::FRAC_PI_4.sin()).abs() < 1e-9, "faces north");
        assert_eq!(m.timestamp.unwrap().sec(), 1000);
        let v = decode_plan(&encode_plan(&plan)).unwrap();
        assert!((v.t0 - 1000.5).abs() < 1e-6 && v.positions.len() == 3 && v.positions[2][1] == 2.0);
        assert!(decode_plan(b"\xff\xff").is_none());
    }
}
