//! The benchmark's obstacle sensing. What the planner is given is chosen by the mission's
//! `[sensing]`: the exact all-round surface cloud (v1), or a forward lidar cast against the true
//! geometry with a short scan memory ([`Sensor`]). The crop to R_obs and M points that follows is
//! `fafp_plan::local_points`, shared with flight.
use crate::geometry::ObstacleField;
use crate::mission::{Mission, Sensing, SensingModel};
use fafp_plan::local_points::PointIndex;
use fafp_types::planner::SensorView;
use fafp_types::Vec3;
use std::collections::VecDeque;

/// One lidar scan from `origin` with heading `yaw` (world frame): for every beam of the
/// `sensing` grid (azimuth across `hfov_deg` centred on the heading, elevation across `vfov_deg`),
/// the first hit on the true geometry closer than `range`. Points in beam order (elevation-major).
pub fn lidar_scan(field: &ObstacleField, origin: &Vec3, yaw: f32, sensing: &Sensing, range: f32) -> Vec<Vec3> {
    let (h, v) = (sensing.h_beams, sensing.v_beams);
    let hf = sensing.hfov_deg.to_radians();
    // A full circle has no duplicate beam at ±180°.
    let az_step = if sensing.hfov_deg >= 360.0 { hf / h as f32 } else { hf / (h - 1) as f32 };
    let az: Vec<f32> = (0..h).map(|i| -0.5 * hf + i as f32 * az_step).collect();
    let (e0, e1) = (sensing.vfov_deg[0].to_radians(), sensing.vfov_deg[1].to_radians());
    let el: Vec<f32> = (0..v).map(|j| e0 + (e1 - e0) * j as f32 / (v - 1) as f32).collect();
    let dirs: Vec<Vec3> = el
        .iter()
        .flat_map(|e| az.iter().map(move |a| Vec3::new(e.cos() * (yaw + a).cos(), e.cos() * (yaw + a).sin(), e.sin())))
        .collect();
    let mut best = vec![range; h * v];
    let wrap = |a: f32| (a + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU) - std::f32::consts::PI;
    for i in field.near(origin, range) {
        let (cx, cy, r) = field.footprint_circle(i);
        let d = (cx - origin.x).hypot(cy - origin.y);
        // Only beams whose azimuth passes the shape's bounding circle can hit it.
        let (centre, half) = if d <= r { (0.0, std::f32::consts::PI) } else { (wrap((cy - origin.y).atan2(cx - origin.x) - yaw), (r / d).asin() + 1e-3) };
        for (ia, a) in az.iter().enumerate() {
            if wrap(a - centre).abs() > half {
                continue;
            }
            for j in 0..v {
                let k = j * h + ia;
                if let Some(t) = field.cast_ray_on(i, origin, &dirs[k], best[k]) {
                    if t < best[k] {
                        best[k] = t;
                    }
                }
            }
        }
    }
    best.iter().zip(&dirs).filter(|(t, _)| **t < range).map(|(t, d)| origin + d * *t).collect()
}

/// The benchmark's obstacle sensing over one episode: the all-round surface cloud, or lidar scans
/// (one per replan) remembered for `memory_s`.
pub struct Sensor {
    sensing: Sensing,
    range: f32,
    /// (time, the scan's field of view, hit points as PointIndex takes them).
    scans: VecDeque<(f32, SensorView, Vec<[f32; 3]>)>,
    current: Option<PointIndex>,
}

impl Sensor {
    pub fn new(mission: &Mission) -> Self {
        Sensor { sensing: mission.sensing.clone(), range: mission.rollout.r_obs, scans: VecDeque::new(), current: None }
    }

    /// The points a replan at time `t` from `origin` facing `yaw` observes, as an index: `cloud`
    /// itself for the all-round model, else the remembered scans including a new one.
    pub fn sense<'a>(&'a mut self, cloud: &'a PointIndex, field: &ObstacleField, t: f32, origin: &Vec3, yaw: f32) -> &'a PointIndex {
        match self.sensing.model {
            SensingModel::AllRound => cloud,
            SensingModel::Lidar => {
                let scan = lidar_scan(field, origin, yaw, &self.sensing, self.range);
                let view = SensorView { origin: *origin, heading: yaw, half_fov: 0.5 * self.sensing.hfov_deg.to_radians(), range: self.range, min_range: 0.0 };
                self.scans.push_back((t, view, scan.iter().map(|p| [p.x, p.y, p.z]).collect()));
                while self.scans.front().is_some_and(|(s, _, _)| t - s > self.sensing.memory_s + 1e-4) {
                    self.scans.pop_front();
                }
                let pts: Vec<[f32; 3]> = self.scans.iter().flat_map(|(_, _, s)| s.iter().copied()).collect();
                self.current.insert(PointIndex::new(&pts))
            }
        }
    }

    /// The fields of view of the remembered scans (world frame); none for the all-round model.
    pub fn views(&self) -> Vec<SensorView> {
        self.scans.iter().map(|(_, v, _)| *v).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(x: f32, y: f32, r: f32) -> crate::geometry::Obstacle {
        crate::geometry::Obstacle::Cylinder { center: [x, y], radius: r, z_min: 0.0, z_max: 8.0 }
    }

    #[test]
    fn lidar_sees_the_first_surface_in_its_field_of_view_only() {
        let sensing = Sensing { model: SensingModel::Lidar, ..Sensing::default() };
        // A near tree straight ahead hides a far one right behind it; a tree behind the sensor and
        // one beyond the range are not seen.
        let field = ObstacleField::new(&[tree(3.0, 0.0, 0.5), tree(6.0, 0.0, 0.3), tree(-3.0, 0.0, 0.5), tree(0.0, 9.5, 0.5)]);
        let o = Vec3::new(0.0, 0.0, 2.5);
        let pts = lidar_scan(&field, &o, 0.0, &sensing, 8.0);
        assert!(!pts.is_empty() && pts.len() <= 64 * 8);
        for p in &pts {
            assert!(field.distance(p, 1.0) < 1e-3, "{p:?} is not on a surface");
            assert!((p - o).norm() < 8.0 && p.x > 0.0, "{p:?}");
            let on_far = ((p.x - 6.0).powi(2) + p.y.powi(2)).sqrt() < 0.31;
            assert!(!on_far, "the occluded tree was hit at {p:?}");
        }
        // Turned around, the sensor sees the tree behind instead.
        let back = lidar_scan(&field, &o, std::f32::consts::PI, &sensing, 8.0);
        assert!(!back.is_empty() && back.iter().all(|p| p.x < 0.0));
    }

    #[test]
    fn sensor_remembers_scans_for_memory_s() {
        let text = format!("{}{}", crate::mission::MINIMAL, "[sensing]\nmodel = \"lidar\"\nmemory_s = 1.0\n");
        let m = Mission::from_toml(&text).unwrap();
        let field = ObstacleField::new(&[tree(3.0, 0.0, 0.5), tree(-3.0, 0.0, 0.5)]);
        let cloud = PointIndex::new(&[]);
        let mut s = Sensor::new(&m);
        let o = Vec3::new(0.0, 0.0, 2.5);
        let n_front = s.sense(&cloud, &field, 0.0, &o, 0.0).within(&o, 8.0).len();
        // 0.8 s later, facing back: both trees are in memory.
        let both = s.sense(&cloud, &field, 0.8, &o, std::f32::consts::PI).within(&o, 8.0);
        assert!(both.iter().any(|p| p.x > 0.0) && both.iter().any(|p| p.x < 0.0) && both.len() > n_front);
        let headings: Vec<f32> = s.views().iter().map(|v| v.heading).collect();
        assert_eq!(headings, vec![0.0, std::f32::consts::PI]);
        assert!(s.views().iter().all(|v| (v.half_fov - 45f32.to_radians()).abs() < 1e-6 && v.range == 8.0));
        // 1.6 s: the first scan is forgotten.
        let later = s.sense(&cloud, &field, 1.6, &o, std::f32::consts::PI).within(&o, 8.0);
        assert!(later.iter().all(|p| p.x < 0.0), "a scan older than memory_s was kept");
        // The all-round model hands back the scene cloud itself.
        let mut all = Sensor::new(&Mission::from_toml(crate::mission::MINIMAL).unwrap());
        let full = PointIndex::new(&[[1.0, 0.0, 2.5]]);
        assert_eq!(all.sense(&full, &field, 0.0, &o, 0.0).within(&o, 8.0).len(), 1);
        assert!(all.views().is_empty());
    }
}
