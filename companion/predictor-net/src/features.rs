//! Feature extraction shared by training and inference (one definition, so they cannot drift).
//!
//! Everything is expressed in a *target-canonical* frame: origin at the current target position,
//! x along the target's current horizontal heading (least-squares velocity over the last 4 samples),
//! z up. The model predicts residuals on constant-velocity extrapolation in this frame; predictions
//! are rotated back into the UAV ego frame. The map is a rigid motion, so distances (ADE/FDE) are the
//! same in both frames.
use crate::error::{NetError, Result};
use fafp_types::Vec3;

/// Per history token: canonical position (3), velocity (3), acceleration (3), relative time (1).
pub const TOKEN_FEATS: usize = 10;
/// Horizontal sectors around the target in which the nearest observed obstacle point is a feature:
/// where the target can go next is where the obstacles leave room (it avoids the same ones).
pub const SECTORS: usize = 16;
/// Sector distances are capped at this range (m), the planner's perception radius.
pub const SECTOR_RANGE: f32 = 8.0;
/// Context: UAV position (3), velocity (3), acceleration (3) in the canonical frame, target speed,
/// target vertical speed, UAV–target distance, then per sector the nearest obstacle point's
/// horizontal distance from the target (capped at SECTOR_RANGE; the cap when the sector is empty).
pub const CTX_FEATS: usize = 12 + SECTORS;
/// Per obstacle point: canonical position (3), horizontal distance to the target (1).
pub const POINT_FEATS: usize = 4;

/// Least-squares velocity over the last `n` samples — the same fit the constant-velocity baseline uses.
pub use fafp_plan::predictor::velocity_fit;

/// The rigid map ego ↔ target-canonical frame plus the constant-velocity state.
#[derive(Clone, Copy, Debug)]
pub struct Canon {
    pub origin: Vec3,
    pub cos: f32,
    pub sin: f32,
    /// Horizontal speed and vertical velocity of the CV fit.
    pub speed: f32,
    pub vz: f32,
}

impl Canon {
    pub fn from_history(h: &[Vec3], dt: f32) -> Canon {
        let origin = h.last().copied().unwrap_or_else(Vec3::zeros);
        let v = velocity_fit(h, 4, dt);
        let vh = v.xy().norm();
        let dir = if vh > 0.2 {
            v
        } else {
            let v8 = velocity_fit(h, 8, dt);
            if v8.xy().norm() > 0.05 {
                v8
            } else {
                Vec3::new(1.0, 0.0, 0.0)
            }
        };
        let th = dir.y.atan2(dir.x);
        Canon { origin, cos: th.cos(), sin: th.sin(), speed: vh, vz: v.z }
    }

    /// Rotate an ego vector into the canonical frame (no translation).
    pub fn rot_in(&self, v: &Vec3) -> Vec3 {
        Vec3::new(self.cos * v.x + self.sin * v.y, -self.sin * v.x + self.cos * v.y, v.z)
    }

    /// Ego point → canonical point.
    pub fn point_in(&self, p: &Vec3) -> Vec3 {
        self.rot_in(&(p - self.origin))
    }

    /// Canonical point → ego point.
    pub fn point_out(&self, q: &Vec3) -> Vec3 {
        Vec3::new(self.cos * q.x - self.sin * q.y, self.sin * q.x + self.cos * q.y, q.z) + self.origin
    }

    /// Constant-velocity extrapolation at steps 1..=H in the canonical frame (row-major H×3).
    pub fn base(&self, horizon: usize, dt: f32) -> Vec<f32> {
        (1..=horizon).flat_map(|i| {
            let t = i as f32 * dt;
            [self.speed * t, 0.0, self.vz * t]
        }).collect()
    }
}

/// Raw (un-normalised) features of one observation.
#[derive(Clone, Debug, PartialEq)]
pub struct RawFeatures {
    /// L × TOKEN_FEATS.
    pub tokens: Vec<f32>,
    /// CTX_FEATS.
    pub ctx: Vec<f32>,
    /// n × POINT_FEATS.
    pub points: Vec<f32>,
    pub n_points: usize,
}

fn finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Extract features; `history` must have exactly `l` finite samples.
#[allow(clippy::too_many_arguments)]
pub fn extract(history: &[Vec3], obstacles: &[Vec3], uav_vel: &Vec3, uav_acc: &Vec3, l: usize, dt: f32, max_points: usize) -> Result<(Canon, RawFeatures)> {
    if history.len() != l {
        return Err(NetError::Input(format!("target history has {} samples, the model needs {l}", history.len())));
    }
    if !history.iter().all(finite) || !finite(uav_vel) || !finite(uav_acc) {
        return Err(NetError::Input("non-finite target history or UAV state".into()));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(NetError::Input(format!("dt {dt} is not positive")));
    }
    let c = Canon::from_history(history, dt);
    let pc: Vec<Vec3> = history.iter().map(|p| c.point_in(p)).collect();
    let vel: Vec<Vec3> = (0..l).map(|i| if i == 0 { (pc[1.min(l - 1)] - pc[0]) / dt } else { (pc[i] - pc[i - 1]) / dt }).collect();
    let acc: Vec<Vec3> = (0..l).map(|i| if i == 0 { (vel[1.min(l - 1)] - vel[0]) / dt } else { (vel[i] - vel[i - 1]) / dt }).collect();
    let mut tokens = Vec::with_capacity(l * TOKEN_FEATS);
    for i in 0..l {
        tokens.extend_from_slice(pc[i].as_slice());
        tokens.extend_from_slice(vel[i].as_slice());
        tokens.extend_from_slice(acc[i].as_slice());
        tokens.push((i as f32 - (l as f32 - 1.0)) * dt);
    }
    let uav = c.point_in(&Vec3::zeros());
    let mut ctx = Vec::with_capacity(CTX_FEATS);
    ctx.extend_from_slice(uav.as_slice());
    ctx.extend_from_slice(c.rot_in(uav_vel).as_slice());
    ctx.extend_from_slice(c.rot_in(uav_acc).as_slice());
    ctx.extend_from_slice(&[c.speed, c.vz, uav.norm()]);
    let mut points = Vec::with_capacity(obstacles.len().min(max_points) * POINT_FEATS);
    let mut n_points = 0;
    let mut sectors = [SECTOR_RANGE; SECTORS];
    for o in obstacles.iter().filter(|o| finite(o)).take(max_points) {
        let q = c.point_in(o);
        let r = q.xy().norm();
        points.extend_from_slice(&[q.x, q.y, q.z, r]);
        n_points += 1;
        let s = sector_of(q.y.atan2(q.x));
        sectors[s] = sectors[s].min(r);
    }
    ctx.extend_from_slice(&sectors);
    Ok((c, RawFeatures { tokens, ctx, points, n_points }))
}

/// Sector index of a canonical bearing (rad); sector 0 is centred straight ahead.
fn sector_of(bearing: f32) -> usize {
    let w = std::f32::consts::TAU / SECTORS as f32;
    ((bearing + 0.5 * w).rem_euclid(std::f32::consts::TAU) / w) as usize % SECTORS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_frame_round_trips_and_cv_base_is_exact_on_a_line() {
        let h: Vec<Vec3> = (0..16).map(|i| Vec3::new(3.0 - 0.3 * i as f32, 1.0 + 0.4 * i as f32, 0.5)).collect();
        let (c, f) = extract(&h, &[Vec3::new(1.0, 2.0, 3.0)], &Vec3::zeros(), &Vec3::zeros(), 16, 0.2, 8).unwrap();
        let p = Vec3::new(-2.0, 7.0, 1.5);
        assert!((c.point_out(&c.point_in(&p)) - p).norm() < 1e-5);
        let base = c.base(64, 0.2);
        let truth = h[15] + Vec3::new(-0.3, 0.4, 0.0) * 64.0;
        assert!((c.point_out(&Vec3::new(base[189], base[190], base[191])) - truth).norm() < 1e-3);
        assert_eq!((f.tokens.len(), f.ctx.len(), f.n_points), (16 * TOKEN_FEATS, CTX_FEATS, 1));
        assert!(extract(&h[..4], &[], &Vec3::zeros(), &Vec3::zeros(), 16, 0.2, 8).is_err());
    }

    #[test]
    fn free_space_sectors_see_the_nearest_point_around_the_target() {
        // Target moving along +x at the origin; one point 2 m ahead, one 3 m to its left.
        let h: Vec<Vec3> = (0..16).map(|i| Vec3::new(-0.3 * (15 - i) as f32, 0.0, 0.0)).collect();
        let pts = [Vec3::new(2.0, 0.0, 1.0), Vec3::new(0.0, 3.0, 1.0), Vec3::new(0.0, 5.0, 1.0)];
        let (_, f) = extract(&h, &pts, &Vec3::zeros(), &Vec3::zeros(), 16, 0.2, 8).unwrap();
        let s = &f.ctx[12..];
        assert_eq!(s.len(), SECTORS);
        assert!((s[0] - 2.0).abs() < 1e-5, "ahead: {}", s[0]);
        assert!((s[SECTORS / 4] - 3.0).abs() < 1e-5, "left: {}", s[SECTORS / 4]);
        assert_eq!(s[SECTORS / 2], SECTOR_RANGE, "behind is empty");
        assert_eq!(sector_of(-1e-3), 0);
    }
}
