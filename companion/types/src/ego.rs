//! The ego frame: origin at the UAV, x axis = horizontal bearing from the UAV to the current
//! target (the companion also yaws toward the target), z up. A rigid transform of the world frame.
use crate::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EgoFrame {
    pub origin: Vec3,
    pub yaw: f32,
    cos: f32,
    sin: f32,
}

impl EgoFrame {
    pub fn new(origin: Vec3, yaw: f32) -> Self {
        let (sin, cos) = yaw.sin_cos();
        EgoFrame { origin, yaw, cos, sin }
    }

    /// Frame at `uav` facing `target`; keeps `fallback_yaw` when the target is (nearly) overhead.
    pub fn facing(uav: Vec3, target: Vec3, fallback_yaw: f32) -> Self {
        let d = target - uav;
        let yaw = if d.x.hypot(d.y) > 0.1 { d.y.atan2(d.x) } else { fallback_yaw };
        EgoFrame::new(uav, yaw)
    }

    pub fn point_to_ego(&self, p: &Vec3) -> Vec3 {
        self.vec_to_ego(&(p - self.origin))
    }

    pub fn vec_to_ego(&self, v: &Vec3) -> Vec3 {
        Vec3::new(self.cos * v.x + self.sin * v.y, -self.sin * v.x + self.cos * v.y, v.z)
    }

    pub fn point_to_world(&self, p: &Vec3) -> Vec3 {
        self.vec_to_world(p) + self.origin
    }

    pub fn vec_to_world(&self, v: &Vec3) -> Vec3 {
        Vec3::new(self.cos * v.x - self.sin * v.y, self.sin * v.x + self.cos * v.y, v.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundtrip_and_target_on_x_axis() {
        let f = EgoFrame::facing(Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 7.0, 3.0), 0.0);
        let t = f.point_to_ego(&Vec3::new(1.0, 7.0, 3.0));
        assert!((t - Vec3::new(5.0, 0.0, 0.0)).norm() < 1e-5);
        let p = Vec3::new(-4.0, 0.5, 9.0);
        assert!((f.point_to_world(&f.point_to_ego(&p)) - p).norm() < 1e-5);
        // target overhead: fallback yaw kept
        assert_eq!(EgoFrame::facing(Vec3::zeros(), Vec3::new(0.0, 0.0, 5.0), 0.7).yaw, 0.7);
    }
}
