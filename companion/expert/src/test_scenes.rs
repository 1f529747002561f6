//! Small fixed scenes shared by the planner tests.
use super::space::{path_length, Space};
use super::GeometricPlanner;
use fafp_bench::geometry::{Obstacle, ObstacleField};
use fafp_types::rng::Rng;
use fafp_types::Vec3;

pub const CLEARANCE: f32 = 0.6;

/// A 0.3 m thick, 8 m wide wall across the straight line from start to goal.
pub fn wall_field() -> ObstacleField {
    ObstacleField::new(&[Obstacle::Box { center: [5.0, 0.0, 3.0], half_extents: [0.15, 4.0, 3.0], yaw: 0.0 }])
}

pub fn open_field() -> ObstacleField {
    ObstacleField::new(&[Obstacle::Cylinder { center: [5.0, 12.0], radius: 0.3, z_min: 0.0, z_max: 8.0 }])
}

pub fn start_goal() -> (Vec3, Vec3) {
    (Vec3::new(0.0, 0.0, 2.5), Vec3::new(10.0, 0.0, 2.5))
}

/// Dense check (2 cm) that every segment keeps `CLEARANCE` and the ends are the query points.
pub fn assert_path_ok(field: &ObstacleField, path: &[Vec3], start: &Vec3, goal: &Vec3) {
    assert!(path.len() >= 2);
    assert!((path[0] - start).norm() < 1e-5 && (path[path.len() - 1] - goal).norm() < 1e-5);
    for w in path.windows(2) {
        assert!(!field.segment_collides(&w[0], &w[1], CLEARANCE - 0.02, 0.02), "segment {:?} → {:?} too close", w[0], w[1]);
    }
}

/// Each planner: straight line in the open, a detour around the wall (flat and 3-D boxes),
/// identical output for the same seed.
pub fn check_planner(make: &mut dyn FnMut() -> Box<dyn GeometricPlanner>) {
    let (s, g) = start_goal();
    let open = open_field();
    let space = Space::new(&open, CLEARANCE, Vec3::new(-2.0, -8.0, 2.5), Vec3::new(12.0, 8.0, 2.5));
    let p = make().solve(&space, &s, &g, &mut Rng::new(1)).expect("open scene path");
    assert_path_ok(&open, &p, &s, &g);
    assert!(path_length(&p) < 10.5);

    let wall = wall_field();
    for (z_lo, z_hi) in [(2.5, 2.5), (1.5, 3.5)] {
        let space = Space::new(&wall, CLEARANCE, Vec3::new(-2.0, -8.0, z_lo), Vec3::new(12.0, 8.0, z_hi));
        let a = make().solve(&space, &s, &g, &mut Rng::new(7)).expect("wall path");
        assert_path_ok(&wall, &a, &s, &g);
        // Around the wall end (y = ±4.6 at least): longer than the straight 10 m.
        assert!(path_length(&a) > 12.0, "length {}", path_length(&a));
        assert!(a.iter().any(|q| q.y.abs() > 4.5));
        let b = make().solve(&space, &s, &g, &mut Rng::new(7)).expect("wall path");
        assert_eq!(a, b, "same seed, same path");
    }
}
