//! Scene ENU ↔ PX4 local NED, with `home` = the PX4 local origin expressed in the scene frame
//! (docs/INTERFACES.md): `n = y − home.y`, `e = x − home.x`, `d = −(z − home.z)`; yaw_ned = π/2 − yaw_enu.
//! Vectors (velocity, acceleration) swap x/y and negate z, without the home offset.
use fafp_types::Vec3;
use std::f32::consts::{FRAC_PI_2, PI};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frames {
    pub home_enu: Vec3,
}

impl Frames {
    pub fn new(home_enu: [f32; 3]) -> Self {
        Frames { home_enu: Vec3::from(home_enu) }
    }

    pub fn point_enu_to_ned(&self, p: &Vec3) -> Vec3 {
        vec_enu_to_ned(&(p - self.home_enu))
    }

    pub fn point_ned_to_enu(&self, p: &Vec3) -> Vec3 {
        vec_ned_to_enu(p) + self.home_enu
    }
}

pub fn vec_enu_to_ned(v: &Vec3) -> Vec3 {
    Vec3::new(v.y, v.x, -v.z)
}

pub fn vec_ned_to_enu(v: &Vec3) -> Vec3 {
    Vec3::new(v.y, v.x, -v.z)
}

/// ENU yaw (0 = east, CCW) → NED yaw (0 = north, CW), wrapped to (−π, π].
pub fn yaw_enu_to_ned(yaw: f32) -> f32 {
    wrap_pi(FRAC_PI_2 - yaw)
}

/// The conversion is its own inverse.
pub fn yaw_ned_to_enu(yaw: f32) -> f32 {
    wrap_pi(FRAC_PI_2 - yaw)
}

pub fn wrap_pi(a: f32) -> f32 {
    let mut w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w += 2.0 * PI;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).norm() < 1e-5
    }

    #[test]
    fn enu_to_ned_axes_and_home() {
        let f = Frames::new([10.0, 20.0, 0.0]);
        // 1 m east, 2 m north, 3 m up of home → n = 2, e = 1, d = −3
        assert!(close(f.point_enu_to_ned(&Vec3::new(11.0, 22.0, 3.0)), Vec3::new(2.0, 1.0, -3.0)));
        assert!(close(f.point_enu_to_ned(&Vec3::new(10.0, 20.0, 0.0)), Vec3::zeros()));
        // velocity north-up
        assert!(close(vec_enu_to_ned(&Vec3::new(0.0, 1.0, 1.0)), Vec3::new(1.0, 0.0, -1.0)));
    }

    #[test]
    fn roundtrip() {
        let f = Frames::new([-3.0, 4.5, 1.0]);
        for p in [Vec3::new(1.0, 2.0, 3.0), Vec3::new(-7.0, 0.25, -1.0)] {
            assert!(close(f.point_ned_to_enu(&f.point_enu_to_ned(&p)), p));
            assert!(close(vec_ned_to_enu(&vec_enu_to_ned(&p)), p));
        }
    }

    #[test]
    fn yaw_conventions() {
        // facing east (ENU 0) = NED yaw +90°; facing north (ENU 90°) = NED 0
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-6);
        assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-6);
        // facing west → NED −90° (wrapped), facing south → NED ±180°
        assert!((yaw_enu_to_ned(PI) + FRAC_PI_2).abs() < 1e-6);
        assert!((yaw_enu_to_ned(-FRAC_PI_2).abs() - PI).abs() < 1e-6);
        for y in [-3.0f32, -1.0, 0.3, 2.9] {
            assert!((wrap_pi(yaw_ned_to_enu(yaw_enu_to_ned(y)) - y)).abs() < 1e-5);
        }
        assert!(wrap_pi(3.0 * PI) <= PI && wrap_pi(3.0 * PI) > -PI);
    }
}
