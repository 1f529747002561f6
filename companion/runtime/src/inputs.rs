//! The companion's memory of its Zenoh inputs (pure: the receive time is passed in). Decodes with
//! [`crate::codec`], gates stamps, counts every rejection, and answers the planning loop's questions:
//! are inputs fresh, what is the target history at Δt spacing, which obstacle points are recent.
//! The scene geometry is never given to the companion: obstacles are only what the lidar saw during
//! the last `point_buffer_s`, plus what it saw near where the vehicle is now during the last
//! `obstacle_memory_s` (the planner), or the last `keep_points_s` (collision prevention).
use crate::codec::cloud::{decode_cloud, CloudObs};
use crate::codec::track::{decode_track, TrackObs};
use crate::codec::{Reject, RejectLog, StampGate};
use crate::config::InputsCfg;
use crate::frames::wrap_pi;
use crate::obstacle_memory::ObstacleMemory;
use fafp_types::planner::SensorView;
use fafp_types::Vec3;
use serde::Serialize;
use std::collections::VecDeque;

/// Views from origins this close (m) and headings this close (deg) to a newer view's count as that
/// view ([`InputStore::recent_views`]).
pub const SAME_VIEW_M: f32 = 0.2;
pub const SAME_VIEW_DEG: f32 = 3.0;

/// Outcome of one ingested payload.
#[derive(Clone, Debug, PartialEq)]
pub enum Ingest {
    Accepted,
    /// `log` = first of a burst of this reason (log it; later ones are only counted).
    Rejected { reason: Reject, log: bool },
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct InputCounts {
    pub tracks: u64,
    pub clouds: u64,
    pub empty_clouds: u64,
    pub dropped_points: u64,
    pub rejected: u64,
}

/// Why the inputs are not usable right now.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Staleness {
    NoTarget,
    TargetStale,
    NoLidar,
    LidarStale,
}

impl Staleness {
    pub fn as_str(&self) -> &'static str {
        match self {
            Staleness::NoTarget => "no_target",
            Staleness::TargetStale => "target_stale",
            Staleness::NoLidar => "no_lidar",
            Staleness::LidarStale => "lidar_stale",
        }
    }
}

/// How far a point seen `age` seconds ago may have moved against the vehicle's own position estimate:
/// each cloud is placed with the estimate of when it was measured, and the estimate drifts (through
/// real PX4 SIH, docs/results/cp_drift_budget). `per_s`·age, at most `max` (m); zero = none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriftBudget {
    pub per_s: f32,
    pub max: f32,
}

impl DriftBudget {
    pub fn at(&self, age: f64) -> f32 {
        (self.per_s * age.max(0.0) as f32).clamp(0.0, self.max.max(0.0))
    }

    /// `p` moved horizontally toward `center` by the budget of `age` (never past it): for distances
    /// and directions from `center`, the same as a point grown by that budget.
    pub fn toward(&self, p: &Vec3, center: &Vec3, age: f64) -> Vec3 {
        let b = self.at(age);
        let d = (p - center).xy();
        let n = d.norm();
        if b <= 0.0 || n <= 1e-6 {
            return *p;
        }
        let s = b.min(n) / n;
        Vec3::new(p.x - d.x * s, p.y - d.y * s, p.z)
    }
}

pub struct InputStore {
    cfg: InputsCfg,
    /// Target observations kept this long (s): history L·Δt plus margin.
    track_keep_s: f64,
    /// Clouds kept this long (s): the longest window anything asks for.
    cloud_keep_s: f64,
    track: VecDeque<TrackObs>,
    clouds: VecDeque<CloudObs>,
    /// What was seen, cell by cell (None: `obstacle_memory_s` = 0).
    memory: Option<ObstacleMemory>,
    track_gate: StampGate,
    cloud_gate: StampGate,
    pub rejects: RejectLog,
    pub counts: InputCounts,
    /// Increments on every accepted track (the planning loop watches it for fresh data).
    pub track_seq: u64,
}

impl InputStore {
    pub fn new(cfg: InputsCfg, history: usize, dt: f32) -> Self {
        let memory = (cfg.obstacle_memory_s > 0.0).then(|| ObstacleMemory::new(cfg.obstacle_memory_voxel_m, cfg.obstacle_memory_s));
        InputStore {
            track_keep_s: history as f64 * dt as f64 + 2.0,
            cloud_keep_s: cfg.point_buffer_s,
            cfg,
            track: VecDeque::new(),
            clouds: VecDeque::new(),
            memory,
            track_gate: StampGate::default(),
            cloud_gate: StampGate::default(),
            rejects: RejectLog::new(1.0),
            counts: InputCounts::default(),
            track_seq: 0,
        }
    }

    fn reject(&mut self, stream: &str, reason: Reject, now: f64) -> Ingest {
        self.counts.rejected += 1;
        Ingest::Rejected { reason, log: self.rejects.record(stream, reason, now) }
    }

    pub fn ingest_track(&mut self, bytes: &[u8], now: f64) -> Ingest {
        let obs = match decode_track(bytes) {
            Ok(o) => o,
            Err(r) => return self.reject("track", r, now),
        };
        if let Err(r) = self.track_gate.check(obs.stamp, now, self.cfg.max_future_s) {
            return self.reject("track", r, now);
        }
        self.track.push_back(obs);
        while self.track.front().is_some_and(|o| obs.stamp - o.stamp > self.track_keep_s) {
            self.track.pop_front();
        }
        self.counts.tracks += 1;
        self.track_seq += 1;
        Ingest::Accepted
    }

    pub fn ingest_cloud(&mut self, bytes: &[u8], now: f64) -> Ingest {
        let obs = match decode_cloud(bytes, self.cfg.max_cloud_points) {
            Ok(o) => o,
            Err(r) => return self.reject("lidar", r, now),
        };
        if obs.points.is_empty() && self.cfg.reject_empty_clouds {
            self.counts.empty_clouds += 1;
            return self.reject("lidar", Reject::Empty, now);
        }
        if let Err(r) = self.cloud_gate.check(obs.stamp, now, self.cfg.max_future_s) {
            return self.reject("lidar", r, now);
        }
        if obs.points.is_empty() {
            self.counts.empty_clouds += 1;
        }
        self.counts.dropped_points += obs.dropped_non_finite as u64;
        let stamp = obs.stamp;
        if let Some(m) = self.memory.as_mut() {
            m.insert(stamp, &obs.points);
        }
        self.clouds.push_back(obs);
        while self.clouds.front().is_some_and(|c| stamp - c.stamp > self.cloud_keep_s) {
            self.clouds.pop_front();
        }
        self.counts.clouds += 1;
        Ingest::Accepted
    }

    /// Keep clouds for at least `s` seconds (collision prevention's memory), whatever
    /// `point_buffer_s` is.
    pub fn keep_points_s(mut self, s: f64) -> Self {
        self.cloud_keep_s = self.cloud_keep_s.max(s);
        self
    }

    pub fn target_age(&self, now: f64) -> Option<f64> {
        self.track.back().map(|o| now - o.stamp)
    }

    pub fn lidar_age(&self, now: f64) -> Option<f64> {
        self.clouds.back().map(|c| now - c.stamp)
    }

    /// `None` when both inputs are fresh enough to plan.
    pub fn staleness(&self, now: f64) -> Option<Staleness> {
        match self.target_age(now) {
            None => return Some(Staleness::NoTarget),
            Some(a) if a > self.cfg.target_stale_s => return Some(Staleness::TargetStale),
            _ => {}
        }
        match self.lidar_age(now) {
            None => Some(Staleness::NoLidar),
            Some(a) if a > self.cfg.lidar_stale_s => Some(Staleness::LidarStale),
            _ => None,
        }
    }

    pub fn latest_target(&self) -> Option<TrackObs> {
        self.track.back().copied()
    }

    /// `n` target positions at `dt` spacing ending at the newest observation (oldest first), linearly
    /// interpolated between observations; times before the first observation repeat it (as the
    /// benchmark repeats the first sample of the track).
    pub fn history(&self, n: usize, dt: f32) -> Option<Vec<Vec3>> {
        let last = self.track.back()?;
        let out = (0..n)
            .map(|k| {
                let t = last.stamp - (n - 1 - k) as f64 * dt as f64;
                self.position_at(t)
            })
            .collect();
        Some(out)
    }

    fn position_at(&self, t: f64) -> Vec3 {
        let i = self.track.partition_point(|o| o.stamp <= t);
        match (i.checked_sub(1).and_then(|j| self.track.get(j)), self.track.get(i)) {
            (Some(a), Some(b)) => {
                let f = ((t - a.stamp) / (b.stamp - a.stamp)).clamp(0.0, 1.0) as f32;
                a.position + (b.position - a.position) * f
            }
            (Some(a), None) => a.position,
            (None, Some(b)) => b.position,
            (None, None) => Vec3::zeros(),
        }
    }

    /// Collision prevention's view from `center`: the points of the clouds measured within
    /// `window_s` of `now` (at most what [`Self::keep_points_s`] kept) and, with `remembered`, the
    /// obstacle memory's points last seen before that (`obstacle_memory_s`: a trunk seen 10 s ago,
    /// beside a vehicle drifting back into it), each moved horizontally toward `center` by `drift`
    /// of its age and kept within `radius` (3-D) of `center` after that move. Without copying the
    /// rest: the streamer asks at every setpoint.
    pub fn points_for_collision_prevention(&self, now: f64, window_s: f64, center: &Vec3, radius: f32, remembered: bool, drift: DriftBudget) -> Vec<Vec3> {
        let r2 = radius * radius;
        // Before its move a point may lie up to the largest budget farther out.
        let before = radius + drift.max.max(0.0);
        let pre2 = before * before;
        let mut out = vec![];
        let mut take = |p: &Vec3, age: f64| {
            if (p - center).norm_squared() <= pre2 {
                let q = drift.toward(p, center, age);
                if (q - center).norm_squared() <= r2 {
                    out.push(q);
                }
            }
        };
        for c in self.clouds.iter().filter(|c| now - c.stamp <= window_s) {
            c.points.iter().for_each(|p| take(p, now - c.stamp));
        }
        if let Some(m) = self.memory.as_ref().filter(|_| remembered) {
            m.older_near_seen(now, window_s, center, before).for_each(|(p, seen)| take(p, now - seen));
        }
        out
    }

    /// Where the sensor was and which way it looked (position, heading) for every cloud measured
    /// within `window_s` of `now`: what collision prevention counts as seen.
    pub fn scan_poses(&self, now: f64, window_s: f64) -> Vec<(Vec3, f32)> {
        self.clouds.iter().filter(|c| now - c.stamp <= window_s).map(|c| (c.sensor, c.heading)).collect()
    }

    /// The fields of view (world frame) of the clouds the planner's points come from (measured within
    /// `point_buffer_s` of `now`), with the configured `lidar_hfov_deg` and `lidar_range_m`; none when
    /// the field of view is unknown (0). A view from within [`SAME_VIEW_M`] and [`SAME_VIEW_DEG`] of a
    /// newer one is left out: a hovering vehicle's 30 scans of 3 s are then a few views, and leaving
    /// one out only shrinks seen space, never grows it.
    ///
    /// Used at `height` (the vehicle's, m), a view from another height starts where the lidar's
    /// vertical field of view (`lidar_vfov_deg`) reaches it, |Δz| / tan(half of it) out, and one
    /// that reaches it nowhere within range is left out: the scans of the climb show a trunk only
    /// below the following altitude (v2 ID 8: the first plan flew into one that only they had
    /// looked at).
    pub fn recent_views(&self, now: f64, height: Option<f32>) -> Vec<SensorView> {
        if self.cfg.lidar_hfov_deg <= 0.0 {
            return vec![];
        }
        let (half_fov, range) = (0.5 * self.cfg.lidar_hfov_deg.to_radians(), self.cfg.lidar_range_m);
        let tan_half_v = (0.5 * self.cfg.lidar_vfov_deg.to_radians()).tan();
        let mut kept: Vec<SensorView> = vec![];
        for (origin, heading) in self.scan_poses(now, self.cfg.point_buffer_s).into_iter().rev() {
            let min_range = match height {
                Some(z) if self.cfg.lidar_vfov_deg > 0.0 && z.is_finite() => (origin.z - z).abs() / tan_half_v,
                _ => 0.0,
            };
            if !(min_range < range) {
                continue;
            }
            let same = |v: &SensorView| (v.origin - origin).norm() < SAME_VIEW_M && wrap_pi(v.heading - heading).abs() < SAME_VIEW_DEG.to_radians();
            if !kept.iter().any(same) {
                kept.push(SensorView { origin, heading, half_fov, range, min_range });
            }
        }
        kept
    }

    /// World points from clouds measured within `point_buffer_s` of `now`.
    pub fn recent_points(&self, now: f64) -> Vec<[f32; 3]> {
        self.points_within(now, self.cfg.point_buffer_s).map(|p| [p.x, p.y, p.z]).collect()
    }

    /// What the planner is given with the vehicle at `vehicle`: [`Self::recent_points`], then the
    /// remembered points last seen before that window (within `obstacle_memory_s`) that lie within
    /// `obstacle_memory_radius_m` of the vehicle.
    pub fn planner_points(&self, now: f64, vehicle: &Vec3) -> Vec<[f32; 3]> {
        let mut out = self.recent_points(now);
        if let Some(m) = &self.memory {
            out.extend(m.older_near(now, self.cfg.point_buffer_s, vehicle, self.cfg.obstacle_memory_radius_m).map(|p| [p.x, p.y, p.z]));
        }
        out
    }

    /// Every point of the clouds measured within `window_s` of `now`.
    fn points_within(&self, now: f64, window_s: f64) -> impl Iterator<Item = &Vec3> {
        self.clouds.iter().filter(move |c| now - c.stamp <= window_s).flat_map(|c| c.points.iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::cloud::encode_cloud;

    fn track(stamp: f64, x: f32) -> Vec<u8> {
        format!(r#"{{"stamp": {stamp}, "frame": "enu", "position": [{x}, 0.0, 2.5], "velocity": [1.0, 0.0, 0.0], "id": 0}}"#).into_bytes()
    }

    fn store() -> InputStore {
        InputStore::new(InputsCfg::default(), 16, 0.2)
    }

    #[test]
    fn freshness_and_backwards_stamps() {
        let mut s = store();
        assert_eq!(s.staleness(100.0), Some(Staleness::NoTarget));
        assert_eq!(s.ingest_track(&track(100.0, 0.0), 100.0), Ingest::Accepted);
        assert_eq!(s.staleness(100.0), Some(Staleness::NoLidar));
        let c = encode_cloud(100.0, [0.0; 3], [1.0, 0.0, 0.0, 0.0], &[[1.0, 0.0, 0.0]]);
        assert_eq!(s.ingest_cloud(&c, 100.0), Ingest::Accepted);
        assert_eq!(s.staleness(100.4), None);
        assert_eq!(s.staleness(100.6), Some(Staleness::LidarStale));
        assert_eq!(s.staleness(101.1), Some(Staleness::TargetStale));
        // going backwards: counted, logged once per burst, not stored
        assert_eq!(s.ingest_track(&track(99.0, 5.0), 100.1), Ingest::Rejected { reason: Reject::StampBackwards, log: true });
        assert_eq!(s.ingest_track(&track(99.5, 5.0), 100.2), Ingest::Rejected { reason: Reject::StampBackwards, log: false });
        assert_eq!(s.ingest_cloud(&c, 100.2), Ingest::Rejected { reason: Reject::StampBackwards, log: true });
        assert_eq!(s.counts.rejected, 3);
        assert_eq!(s.rejects.counts["track/stamp_backwards"], 2);
        assert_eq!(s.latest_target().unwrap().position.x, 0.0);
    }

    #[test]
    fn history_is_resampled_at_dt() {
        let mut s = store();
        // 10 Hz observations of x = t − 100
        for k in 0..40 {
            let t = 100.0 + 0.1 * k as f64;
            s.ingest_track(&track(t, (t - 100.0) as f32), t);
        }
        let h = s.history(16, 0.2).unwrap();
        assert_eq!(h.len(), 16);
        assert!((h[15].x - 3.9).abs() < 1e-4);
        assert!((h[14].x - 3.7).abs() < 1e-4);
        assert!((h[0].x - 0.9).abs() < 1e-4);
        // fewer observations than the history span: the first one is repeated
        let mut s = store();
        s.ingest_track(&track(100.0, 1.0), 100.0);
        s.ingest_track(&track(100.2, 2.0), 100.2);
        let h = s.history(16, 0.2).unwrap();
        assert_eq!(h[0].x, 1.0);
        assert_eq!(h[15].x, 2.0);
    }

    #[test]
    fn point_buffer_is_short_lived() {
        let mut s = store();
        s.cfg.point_buffer_s = 1.0;
        let id = [1.0, 0.0, 0.0, 0.0];
        s.ingest_cloud(&encode_cloud(100.0, [0.0; 3], id, &[[1.0, 0.0, 0.0]]), 100.0);
        s.ingest_cloud(&encode_cloud(100.5, [0.0; 3], id, &[[2.0, 0.0, 0.0], [3.0, 0.0, 0.0]]), 100.5);
        assert_eq!(s.recent_points(100.6).len(), 3);
        assert_eq!(s.recent_points(101.2).len(), 2);
        s.ingest_cloud(&encode_cloud(101.6, [0.0; 3], id, &[]), 101.6);
        assert_eq!(s.counts.empty_clouds, 1);
        assert_eq!(s.recent_points(101.6).len(), 0);
        assert_eq!(s.staleness(101.6), Some(Staleness::NoTarget));
    }

    #[test]
    fn near_identical_views_count_once() {
        let mut s = store();
        let yaw = |deg: f64| [(deg.to_radians() / 2.0).cos(), 0.0, 0.0, (deg.to_radians() / 2.0).sin()];
        // Hovering: 0.05 m and 1 degree apart, then a turn to 10 degrees, then a move of 0.5 m.
        s.ingest_cloud(&encode_cloud(100.0, [0.0, 0.0, 2.5], yaw(0.0), &[]), 100.0);
        s.ingest_cloud(&encode_cloud(100.1, [0.05, 0.0, 2.5], yaw(1.0), &[]), 100.1);
        s.ingest_cloud(&encode_cloud(100.2, [0.05, 0.0, 2.5], yaw(10.0), &[]), 100.2);
        s.ingest_cloud(&encode_cloud(100.3, [0.55, 0.0, 2.5], yaw(10.0), &[]), 100.3);
        let v = s.recent_views(100.3, None);
        assert_eq!(v.len(), 3, "{v:?}");
        assert!((v[0].origin.x - 0.55).abs() < 1e-6, "the newest first");
        assert!((v[2].heading - 1f32.to_radians()).abs() < 1e-5, "the newer of the two near-identical views is kept");
        // Headings across ±180 degrees are near too.
        let mut s = store();
        s.ingest_cloud(&encode_cloud(100.0, [0.0, 0.0, 2.5], yaw(179.0), &[]), 100.0);
        s.ingest_cloud(&encode_cloud(100.1, [0.0, 0.0, 2.5], yaw(-179.0), &[]), 100.1);
        assert_eq!(s.recent_views(100.1, None).len(), 1);
    }

    #[test]
    fn views_from_another_height_start_where_they_reach_it() {
        let mut s = store();
        let id = [1.0, 0.0, 0.0, 0.0];
        // Scans of the climb at 0.5 m, then one at the following altitude.
        s.ingest_cloud(&encode_cloud(100.0, [0.0, 0.0, 0.5], id, &[]), 100.0);
        s.ingest_cloud(&encode_cloud(100.1, [0.0, 0.0, 2.2], id, &[]), 100.1);
        s.ingest_cloud(&encode_cloud(100.2, [1.0, 0.0, 2.5], id, &[]), 100.2);
        let v = s.recent_views(100.2, Some(2.5));
        // ±15°: 0.3 m below reaches 2.5 m from 1.12 m out; 2 m below only from 7.46 m.
        assert_eq!(v.len(), 3, "{v:?}");
        assert_eq!(v[0].min_range, 0.0);
        assert!((v[1].min_range - 0.3 / 15f32.to_radians().tan()).abs() < 1e-3, "{v:?}");
        assert!((v[2].min_range - 2.0 / 15f32.to_radians().tan()).abs() < 1e-3, "{v:?}");
        // From 2.5 m below, nowhere within the 8 m range: left out.
        assert_eq!(s.recent_views(100.2, Some(3.0)).len(), 2);
        // Height unknown, or the vertical field of view: the whole sectors.
        assert!(s.recent_views(100.2, None).iter().all(|v| v.min_range == 0.0));
        s.cfg.lidar_vfov_deg = 0.0;
        assert!(s.recent_views(100.2, Some(3.0)).iter().all(|v| v.min_range == 0.0));
    }

    #[test]
    fn the_planner_keeps_what_was_seen_near_the_vehicle() {
        let mut s = InputStore::new(InputsCfg { point_buffer_s: 3.0, obstacle_memory_s: 30.0, obstacle_memory_radius_m: 3.0, ..InputsCfg::default() }, 16, 0.2);
        let id = [1.0, 0.0, 0.0, 0.0];
        // A trunk 1.5 m beside the vehicle and a tree 6 m ahead, seen once; then the lidar looks away.
        s.ingest_cloud(&encode_cloud(100.0, [0.0; 3], id, &[[0.0, 1.53, 0.03], [6.03, 0.03, 0.03]]), 100.0);
        s.ingest_cloud(&encode_cloud(110.0, [0.0; 3], id, &[[-4.03, 0.03, 0.03]]), 110.0);
        assert_eq!(s.recent_points(110.0).len(), 1, "the 3 s window has only the new cloud");
        let pts = s.planner_points(110.0, &Vec3::zeros());
        assert_eq!(pts.len(), 2, "the trunk within 3 m is remembered, the tree 6 m away is not: {pts:?}");
        assert!((pts[1][1] - 1.53).abs() < 1e-6);
        assert_eq!(s.planner_points(110.0, &Vec3::new(0.0, 5.0, 0.0)).len(), 1, "from there the trunk is 3.5 m away");
        let later = s.planner_points(131.0, &Vec3::new(-3.0, 0.0, 0.0));
        assert_eq!(later.len(), 1, "the point seen 21 s ago 1 m away is kept, the trunk seen 31 s ago is not: {later:?}");
        assert!((later[0][0] + 4.03).abs() < 1e-6);
        // Off: the planner gets the point buffer only.
        let mut off = InputStore::new(InputsCfg { obstacle_memory_s: 0.0, ..InputsCfg::default() }, 16, 0.2);
        off.ingest_cloud(&encode_cloud(100.0, [0.0; 3], id, &[[0.0, 1.53, 0.03]]), 100.0);
        assert!(off.planner_points(110.0, &Vec3::zeros()).is_empty());
    }

    #[test]
    fn collision_prevention_remembers_longer_than_the_planner() {
        // The planner sees 3 s (the default point_buffer_s), collision prevention 8 s.
        let mut s = store().keep_points_s(8.0);
        let id = [1.0, 0.0, 0.0, 0.0];
        let none = DriftBudget::default();
        let near = |s: &InputStore, now, window| s.points_for_collision_prevention(now, window, &Vec3::zeros(), 3.0, false, none);
        s.ingest_cloud(&encode_cloud(100.0, [0.0; 3], id, &[[1.0, 0.0, 0.0], [5.0, 0.0, 0.0]]), 100.0);
        s.ingest_cloud(&encode_cloud(106.0, [0.0; 3], id, &[[2.0, 0.0, 0.0]]), 106.0);
        assert_eq!(s.recent_points(106.0).len(), 1, "the planner's window is 3 s");
        assert_eq!(near(&s, 106.0, 8.0).len(), 2, "6 s old points stay for collision prevention, within its range only");
        s.ingest_cloud(&encode_cloud(108.5, [0.0; 3], id, &[]), 108.5);
        assert_eq!(near(&s, 108.5, 8.0).len(), 1, "and go after 8 s");
        // Asking for less than is kept is honoured.
        assert_eq!(near(&s, 108.5, 1.0).len(), 0);
    }

    #[test]
    fn collision_prevention_can_read_the_obstacle_memory() {
        // Seen at 100 s, gone from the 8 s cloud window at 110 s, still remembered (30 s).
        let mut s = store().keep_points_s(8.0);
        let id = [1.0, 0.0, 0.0, 0.0];
        let none = DriftBudget::default();
        s.ingest_cloud(&encode_cloud(100.0, [0.0; 3], id, &[[1.0, 0.0, 0.0], [2.9, 0.0, 2.0]]), 100.0);
        s.ingest_cloud(&encode_cloud(110.0, [0.0; 3], id, &[[0.0, 2.0, 0.0]]), 110.0);
        assert_eq!(s.points_for_collision_prevention(110.0, 8.0, &Vec3::zeros(), 3.0, false, none).len(), 1);
        let near = s.points_for_collision_prevention(110.0, 8.0, &Vec3::zeros(), 3.0, true, none);
        assert_eq!(near.len(), 2, "the remembered point within 3 m (in 3-D) joins the fresh one: {near:?}");
        assert!(near.iter().any(|p| (p.x - 1.0).abs() < 0.06 && p.y.abs() < 0.06));
        assert!(s.points_for_collision_prevention(140.5, 8.0, &Vec3::zeros(), 3.0, true, none).is_empty(), "forgotten after obstacle_memory_s");
    }

    #[test]
    fn older_points_come_nearer_by_the_drift_budget() {
        let mut s = store().keep_points_s(8.0);
        let id = [1.0, 0.0, 0.0, 0.0];
        let drift = DriftBudget { per_s: 0.05, max: 0.3 };
        s.ingest_cloud(&encode_cloud(100.0, [0.0; 3], id, &[[1.0, 0.0, 0.5]]), 100.0);
        s.ingest_cloud(&encode_cloud(104.0, [0.0; 3], id, &[[0.0, -2.0, 0.0], [0.05, 0.0, 0.0]]), 104.0);
        s.ingest_cloud(&encode_cloud(110.0, [0.0; 3], id, &[[3.1, 0.0, 0.0]]), 110.0);
        let near = s.points_for_collision_prevention(110.0, 8.0, &Vec3::zeros(), 3.0, true, drift);
        let at = |x: f32, y: f32| near.iter().any(|p| (p.x - x).abs() < 0.02 && (p.y - y).abs() < 0.02);
        assert!(at(0.7, 0.0), "10 s old (remembered): 0.3 m nearer (capped), height kept: {near:?}");
        assert!(near.iter().any(|p| (p.z - 0.5).abs() < 0.06));
        assert!(at(0.0, -1.7), "6 s old: 0.3 m nearer");
        assert!(at(0.0, 0.0), "never moved past the vehicle");
        assert!(!near.iter().any(|p| p.x > 3.0), "a fresh point beyond the radius stays out");
        assert_eq!(drift.at(2.0), 0.1);
        assert_eq!(DriftBudget::default().toward(&Vec3::new(1.0, 0.0, 0.0), &Vec3::zeros(), 50.0), Vec3::new(1.0, 0.0, 0.0));
    }
}
