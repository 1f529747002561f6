//! The vehicle as every planner and predictor sees it: its kinematic state and its limits.
use crate::Vec3;

/// UAV kinematic state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UavState {
    pub position: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
}

/// Limits every planner respects; altitudes in the ego frame (z relative to the UAV).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub max_speed: f32,
    pub max_accel: f32,
    pub z_min: f32,
    pub z_max: f32,
    /// Desired flight altitude, ego z.
    pub altitude: f32,
}
