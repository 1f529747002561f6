//! Deterministic scene generation: mission + effective episode index → obstacles, target route,
//! UAV start and obstacle surface cloud. Candidate `c` of a group is seeded from
//! (episode_seed, group name, c); a candidate whose target route fails is skipped and counted, and
//! the next candidate is tried, so every group has exactly `episodes` effective episodes.
use fafp_types::error::{CoreError, Result};
use crate::geometry::{Obstacle, ObstacleField};
use crate::mission::{Layout, Mission};
use fafp_types::rng::{hash_str, Rng};
use crate::target_path::{self, ClearanceGrid, RouteSpec};
use fafp_types::Vec3;
use serde::{Deserialize, Serialize};

pub const SCHEMA: &str = "fafp.scene.v1";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetTrack {
    /// Time of `positions[0]` (s); the rollout starts at t = 0.
    pub t0: f32,
    pub dt: f32,
    pub positions: Vec<[f32; 3]>,
    pub velocities: Vec<[f32; 3]>,
}

impl TargetTrack {
    /// Sample index of time `t` (rounded to the grid), clamped to the track.
    pub fn index_at(&self, t: f32) -> usize {
        (((t - self.t0) / self.dt).round().max(0.0) as usize).min(self.positions.len() - 1)
    }

    pub fn pos(&self, i: usize) -> Vec3 {
        Vec3::from(self.positions[i.min(self.positions.len() - 1)])
    }

    pub fn vel(&self, i: usize) -> Vec3 {
        Vec3::from(self.velocities[i.min(self.velocities.len() - 1)])
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavStart {
    pub position: [f32; 3],
    pub velocity: [f32; 3],
    pub yaw: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RolloutInfo {
    pub replans: usize,
    pub k_exec: usize,
    pub horizon: usize,
    pub history: usize,
}

/// One benchmark episode, exactly as exported to JSON (docs/INTERFACES.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub schema: String,
    pub mission: String,
    pub group: String,
    pub episode: usize,
    pub candidate: usize,
    pub seed: u64,
    pub dt: f32,
    pub uav_radius: f32,
    pub flight_altitude: f32,
    pub bounds: Bounds,
    pub obstacles: Vec<Obstacle>,
    pub target: TargetTrack,
    pub uav_start: UavStart,
    pub rollout: RolloutInfo,
    pub surface_points: Vec<[f32; 3]>,
}

impl Scene {
    /// Check a scene read from outside (e.g. a hand-edited JSON) before use.
    pub fn validate(&self) -> Result<()> {
        let bad = |f: &str, r: &str| Err(CoreError::InvalidInput(format!("scene field `{f}`: {r}")));
        if self.schema != SCHEMA {
            return bad("schema", &format!("expected {SCHEMA}, got {}", self.schema));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad("dt", "must be > 0");
        }
        if self.target.positions.is_empty() || self.target.positions.len() != self.target.velocities.len() {
            return bad("target.positions", "must be non-empty and as long as target.velocities");
        }
        if self.target.positions.iter().chain(&self.target.velocities).flatten().any(|x| !x.is_finite()) {
            return bad("target", "non-finite coordinate");
        }
        if let Some(i) = self.obstacles.iter().position(|o| !o.is_valid()) {
            return bad(&format!("obstacles[{i}]"), "non-finite or non-positive size");
        }
        if self.surface_points.iter().flatten().any(|x| !x.is_finite()) {
            return bad("surface_points", "non-finite coordinate");
        }
        Ok(())
    }
}

/// Outcome of the generator for one group: the effective scenes and the skipped candidates.
pub struct GroupScenes {
    pub scenes: Vec<Scene>,
    pub skipped: Vec<(usize, String)>,
}

/// Number of target samples: history before t = 0, the episode, and one horizon past its end.
fn target_samples(m: &Mission) -> usize {
    let r = &m.rollout;
    (r.history - 1) + r.max_replans * r.k_exec + r.horizon + 1
}

/// The shared motion stream when the mission names one, else the group's own stream.
fn pick<'a>(motion: &'a mut Option<Rng>, rng: &'a mut Rng) -> &'a mut Rng {
    match motion {
        Some(t) => t,
        None => rng,
    }
}

/// Generate candidate `c` of a mission (Err = skipped candidate).
pub fn generate_candidate(m: &Mission, c: usize) -> Result<Scene> {
    let mut rng = Rng::derive(m.episode_seed, &[hash_str(&m.name), c as u64]);
    // The target's and the start's draws: the group's own stream, or one shared by name.
    let mut motion = m.target.motion_stream.as_ref().map(|s| Rng::derive(m.episode_seed, &[hash_str(s), c as u64, 1]));
    let r = &m.rollout;
    let speed = pick(&mut motion, &mut rng).uniform_f32(m.target.speed[0], m.target.speed[1]);
    // Path origin is 2 s before the first history sample so the UAV start fits behind the target.
    let lead_time = 2.0f32;
    let t_hist = (r.history - 1) as f32 * r.dt;
    let samples_from_origin = target_samples(m) + (lead_time / r.dt).round() as usize;
    let needed_len = speed * m.arena.length_factor * samples_from_origin as f32 * r.dt;
    let half_w = 0.5 * m.arena.width;
    let end_x = needed_len;
    let lo = [-m.arena.margin, -half_w];
    let hi = [end_x + m.arena.margin, half_w];
    let start = [0.0f32, pick(&mut motion, &mut rng).uniform_f32(-0.3, 0.3) * half_w];

    let layout = m.obstacles.layouts[rng.below(m.obstacles.layouts.len())];
    let obstacles = place_obstacles(m, layout, lo, hi, &mut rng);
    let field = ObstacleField::new(&obstacles);
    let grid = ClearanceGrid::new(&field, lo, hi, m.arena.grid, m.target.altitude);
    let spec = RouteSpec {
        start,
        end_x,
        half_width: half_w - 1.0,
        leg_length: m.target.leg_length,
        lateral_spread: m.target.lateral_spread,
        clearance: m.target.clearance,
        altitude: m.target.altitude,
        speed,
        max_lateral_accel: m.target.max_lateral_accel,
        max_longitudinal_accel: m.target.max_longitudinal_accel,
        comfort: m.target.route_comfort,
        speed_wave: m.target.speed_wave,
        agility: m.target.agility.clone(),
        repair: m.target.repair_route,
        min_x: lo[0] + 2.0,
        dt: r.dt,
        samples: samples_from_origin,
    };
    let route = target_path::generate(&field, &grid, &spec, pick(&mut motion, &mut rng))?;
    // Drop the lead-in: sample 0 of the exported track is the first history sample (t = -t_hist).
    let skip = (lead_time / r.dt).round() as usize;
    let positions: Vec<[f32; 3]> = route.positions[skip..].iter().map(|p| [p.x, p.y, p.z]).collect();
    let velocities: Vec<[f32; 3]> = route.velocities[skip..].iter().map(|p| [p.x, p.y, p.z]).collect();
    let track = TargetTrack { t0: -t_hist, dt: r.dt, positions, velocities };

    let i0 = track.index_at(0.0) + skip;
    let p_start = match m.uav.start_distance {
        None => {
            // `start_behind` metres of arc length behind the target's t = 0 position.
            let mut back = 0.0f32;
            let mut j = i0;
            while j > 0 && back < m.uav.start_behind {
                back += (route.positions[j] - route.positions[j - 1]).norm();
                j -= 1;
            }
            route.positions[j]
        }
        Some(dist) => spread_start(m, &field, &route.positions, i0, dist, lo, hi, pick(&mut motion, &mut rng))?,
    };
    let to_target = route.positions[i0] - p_start;
    let uav_start = UavStart { position: [p_start.x, p_start.y, m.target.altitude], velocity: [0.0; 3], yaw: to_target.y.atan2(to_target.x) };
    if field.collides(&p_start, m.uav.radius) {
        return Err(CoreError::TargetPath("UAV start inside an obstacle".into()));
    }
    let surface_points = surface_cloud(&obstacles, m.obstacles.surface_step, m.obstacles.surface_top);
    Ok(Scene {
        schema: SCHEMA.into(),
        mission: m.name.clone(),
        group: m.name.clone(),
        episode: 0,
        candidate: c,
        seed: m.episode_seed,
        dt: r.dt,
        uav_radius: m.uav.radius,
        flight_altitude: m.target.altitude,
        bounds: Bounds { min: [lo[0], lo[1], 0.0], max: [hi[0], hi[1], m.obstacles.height[1].max(m.uav.altitude_band[1])] },
        obstacles,
        target: track,
        uav_start,
        rollout: RolloutInfo { replans: r.max_replans, k_exec: r.k_exec, horizon: r.horizon, history: r.history },
        surface_points,
    })
}

/// Free start clearance required of a spread start (m, beyond the UAV radius).
const START_CLEARANCE: f32 = 0.3;
/// Draws of distance and bearing before the candidate is skipped.
const START_TRIES: usize = 16;

/// A start at U(`dist`) metres from the target's t = 0 position `route[i0]`, at a bearing of
/// U(`uav.start_bearing_deg`) to either side of straight behind the target's heading, inside the
/// arena with `START_CLEARANCE` around the UAV.
#[allow(clippy::too_many_arguments)]
fn spread_start(m: &Mission, field: &ObstacleField, route: &[Vec3], i0: usize, dist: [f32; 2], lo: [f32; 2], hi: [f32; 2], rng: &mut Rng) -> Result<Vec3> {
    let target = route[i0];
    // Heading: the last non-zero step before t = 0 (the target may be stopped).
    let mut j = i0;
    while j > 0 && (route[j] - route[j - 1]).xy().norm() < 1e-3 {
        j -= 1;
    }
    let step = if j > 0 { route[j] - route[j - 1] } else { Vec3::new(1.0, 0.0, 0.0) };
    let h = step.y.atan2(step.x);
    let b = m.uav.start_bearing_deg;
    for _ in 0..START_TRIES {
        let d = rng.uniform_f32(dist[0], dist[1]);
        let side = if rng.f64() < 0.5 { -1.0 } else { 1.0 };
        let a = h + std::f32::consts::PI + side * rng.uniform_f32(b[0], b[1]).to_radians();
        let p = Vec3::new(target.x + d * a.cos(), target.y + d * a.sin(), m.target.altitude);
        let inside = p.x > lo[0] + 1.0 && p.x < hi[0] - 1.0 && p.y > lo[1] + 1.0 && p.y < hi[1] - 1.0;
        if inside && !field.collides(&p, m.uav.radius + START_CLEARANCE) {
            return Ok(p);
        }
    }
    Err(CoreError::TargetPath(format!("no free UAV start in {START_TRIES} draws")))
}

/// Walk candidates until `episode + 1` effective scenes exist; return episode `episode`.
pub fn generate_episode(m: &Mission, episode: usize) -> Result<Scene> {
    if episode >= m.episodes {
        return Err(CoreError::EpisodeRange { mission: m.name.clone(), episode, episodes: m.episodes });
    }
    let mut found = 0usize;
    for c in 0..m.max_candidates {
        if let Ok(mut s) = generate_candidate(m, c) {
            if found == episode {
                s.episode = episode;
                return Ok(s);
            }
            found += 1;
        }
    }
    Err(CoreError::TargetPath(format!("only {found} of {} candidates produced a route", m.max_candidates)))
}

/// All effective scenes of a group, with the skipped candidates and their reasons.
pub fn generate_group(m: &Mission) -> Result<GroupScenes> {
    let mut scenes = vec![];
    let mut skipped = vec![];
    for c in 0..m.max_candidates {
        if scenes.len() == m.episodes {
            break;
        }
        match generate_candidate(m, c) {
            Ok(mut s) => {
                s.episode = scenes.len();
                scenes.push(s);
            }
            Err(e) => skipped.push((c, e.to_string())),
        }
    }
    if scenes.len() < m.episodes {
        return Err(CoreError::TargetPath(format!(
            "mission `{}`: {} of {} episodes after {} candidates",
            m.name,
            scenes.len(),
            m.episodes,
            m.max_candidates
        )));
    }
    Ok(GroupScenes { scenes, skipped })
}

/// Bounding radius of an obstacle footprint around its centre, for spacing checks.
fn footprint_radius(o: &Obstacle) -> (f32, f32, f32) {
    let f = o.footprint();
    let (cx, cy) = (0.5 * (f[0] + f[2]), 0.5 * (f[1] + f[3]));
    let r = match o {
        Obstacle::Box { half_extents, .. } => (half_extents[0].powi(2) + half_extents[1].powi(2)).sqrt(),
        _ => 0.5 * (f[2] - f[0]).max(f[3] - f[1]),
    };
    (cx, cy, r)
}

/// One obstacle (or blob: several spheres) of a kind drawn from the shape mix, at (x, y).
fn make_obstacle(m: &Mission, x: f32, y: f32, yaw_hint: Option<f32>, rng: &mut Rng) -> Vec<Obstacle> {
    let o = &m.obstacles;
    let w = [o.shapes.cylinder, o.shapes.box_, o.shapes.wall, o.shapes.sphere, o.shapes.blob];
    let h = rng.uniform_f32(o.height[0], o.height[1]);
    let alt = m.target.altitude;
    match rng.weighted(&w) {
        0 => vec![Obstacle::Cylinder { center: [x, y], radius: rng.uniform_f32(o.cylinder_radius[0], o.cylinder_radius[1]), z_min: 0.0, z_max: h }],
        1 => vec![Obstacle::Box {
            center: [x, y, 0.5 * h],
            half_extents: [rng.uniform_f32(o.box_half[0], o.box_half[1]), rng.uniform_f32(o.box_half[0], o.box_half[1]), 0.5 * h],
            yaw: rng.uniform_f32(0.0, std::f32::consts::PI),
        }],
        2 => {
            let yaw = yaw_hint.unwrap_or_else(|| rng.uniform_f32(0.0, std::f32::consts::PI));
            vec![Obstacle::Box {
                center: [x, y, 0.5 * h],
                half_extents: [0.5 * rng.uniform_f32(o.wall_length[0], o.wall_length[1]), 0.5 * o.wall_thickness, 0.5 * h],
                yaw,
            }]
        }
        3 => {
            let r = rng.uniform_f32(o.sphere_radius[0], o.sphere_radius[1]);
            vec![Obstacle::Sphere { center: [x, y, rng.uniform_f32((alt - 1.5).max(r), alt + 1.5)], radius: r }]
        }
        _ => {
            let r0 = rng.uniform_f32(o.sphere_radius[0], o.sphere_radius[1]);
            let zc = rng.uniform_f32((alt - 1.0).max(r0), alt + 1.0);
            let lobes = 3 + rng.below(3);
            (0..lobes)
                .map(|k| {
                    let (dx, dy, dz) = if k == 0 { (0.0, 0.0, 0.0) } else { (rng.normal() as f32 * 0.5 * r0, rng.normal() as f32 * 0.5 * r0, rng.normal() as f32 * 0.4 * r0) };
                    let r = r0 * rng.uniform_f32(0.5, 0.9);
                    Obstacle::Sphere { center: [x + dx, y + dy, (zc + dz).max(r)], radius: r }
                })
                .collect()
        }
    }
}

/// Obstacles placed so far, with the footprint circles the spacing rule checks against.
struct Placer<'m> {
    m: &'m Mission,
    lo: [f32; 2],
    hi: [f32; 2],
    placed: Vec<(f32, f32, f32)>,
    out: Vec<Obstacle>,
}

impl Placer<'_> {
    /// Place an obstacle drawn from the shape mix at (x, y) if it keeps `min_gap` to all others.
    fn try_place(&mut self, x: f32, y: f32, yaw: Option<f32>, rng: &mut Rng) -> bool {
        if x < self.lo[0] || x > self.hi[0] || y < self.lo[1] || y > self.hi[1] {
            return false;
        }
        let cand = make_obstacle(self.m, x, y, yaw, rng);
        let fr: Vec<_> = cand.iter().map(footprint_radius).collect();
        let gap = self.m.obstacles.min_gap;
        let ok = fr.iter().all(|&(cx, cy, r)| self.placed.iter().all(|&(px, py, pr)| ((cx - px).powi(2) + (cy - py).powi(2)).sqrt() >= r + pr + gap));
        if ok {
            self.placed.extend(fr);
            self.out.extend(cand);
        }
        ok
    }

    /// Place `n` obstacles at positions from `draw` (at most 30·n tries).
    fn scatter(&mut self, n: usize, rng: &mut Rng, mut draw: impl FnMut(&mut Rng) -> (f32, f32)) {
        let mut placed = 0;
        for _ in 0..n * 30 {
            if placed >= n {
                break;
            }
            let (x, y) = draw(rng);
            if self.try_place(x, y, None, rng) {
                placed += 1;
            }
        }
    }
}

/// Place obstacles over the arena by layout. All layouts share one spacing rule (footprint circles
/// at least `min_gap` apart) so densities are comparable.
fn place_obstacles(m: &Mission, layout: Layout, lo: [f32; 2], hi: [f32; 2], rng: &mut Rng) -> Vec<Obstacle> {
    let o = &m.obstacles;
    let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
    let n_target = (o.density * area).round() as usize;
    let mut p = Placer { m, lo, hi, placed: vec![], out: vec![] };
    let uniform = |rng: &mut Rng| (rng.uniform_f32(lo[0], hi[0]), rng.uniform_f32(lo[1], hi[1]));
    match layout {
        Layout::Uniform => p.scatter(n_target, rng, uniform),
        Layout::Clustered => {
            // Clusters of ~8 obstacles, σ = 2.5 m, with open ground between clusters.
            let n_clusters = (n_target / 8).max(1);
            let centres: Vec<(f32, f32)> = (0..n_clusters).map(|_| (rng.uniform_f32(lo[0], hi[0]), rng.uniform_f32(lo[1], hi[1]))).collect();
            p.scatter(n_target, rng, |rng| {
                let (cx, cy) = centres[rng.below(n_clusters)];
                (cx + 2.5 * rng.normal() as f32, cy + 2.5 * rng.normal() as f32)
            });
        }
        Layout::Rows => {
            // Rows across the route (along y), spaced so the density matches; 15 % of slots empty.
            let along = 1.6f32;
            let row_gap = (1.0 / (o.density * along)).max(2.0);
            let mut x = lo[0] + rng.uniform_f32(0.0, row_gap);
            while x < hi[0] {
                let mut y = lo[1] + rng.uniform_f32(0.0, along);
                let jitter = rng.uniform_f32(-0.15, 0.15);
                while y < hi[1] {
                    if rng.f64() > 0.15 {
                        p.try_place(x + 0.2 * rng.normal() as f32 + jitter * (y - lo[1]), y, Some(std::f32::consts::FRAC_PI_2 + jitter), rng);
                    }
                    y += along * rng.uniform_f32(0.9, 1.3);
                }
                x += row_gap * rng.uniform_f32(0.8, 1.2);
            }
        }
        Layout::Gap => {
            // Barrier lines across the route, each with 1–2 gaps of 2.2–3.2 m, plus sparse clutter.
            let spacing = 12.0f32;
            let mut x = lo[0] + 8.0;
            while x < hi[0] - 4.0 {
                let gaps: Vec<(f32, f32)> = (0..1 + rng.below(2))
                    .map(|_| {
                        let c = rng.uniform_f32(lo[1] + 3.0, hi[1] - 3.0);
                        (c, rng.uniform_f32(2.2, 3.2))
                    })
                    .collect();
                let mut y = lo[1];
                while y < hi[1] {
                    let in_gap = gaps.iter().any(|&(c, w)| (y - c).abs() < 0.5 * w + 0.6);
                    if !in_gap {
                        p.try_place(x, y, Some(std::f32::consts::FRAC_PI_2), rng);
                    }
                    y += 1.1;
                }
                x += spacing * rng.uniform_f32(0.8, 1.2);
            }
            p.scatter(n_target / 2, rng, uniform);
        }
    }
    p.out
}

/// Sample obstacle surfaces every ~`step` metres, up to height `top`.
pub fn surface_cloud(obstacles: &[Obstacle], step: f32, top: f32) -> Vec<[f32; 3]> {
    let mut pts = vec![];
    let rings = |z0: f32, z1: f32| -> Vec<f32> {
        let (z0, z1) = (z0.max(0.0), z1.min(top));
        if z1 < z0 {
            return vec![];
        }
        let n = ((z1 - z0) / step).floor() as usize;
        (0..=n).map(|k| z0 + k as f32 * step).collect()
    };
    for o in obstacles {
        match *o {
            Obstacle::Cylinder { center, radius, z_min, z_max } => {
                let n = ((std::f32::consts::TAU * radius / step).ceil() as usize).max(6);
                for z in rings(z_min, z_max) {
                    for k in 0..n {
                        let a = std::f32::consts::TAU * k as f32 / n as f32;
                        pts.push([center[0] + radius * a.cos(), center[1] + radius * a.sin(), z]);
                    }
                }
            }
            Obstacle::Box { center, half_extents, yaw } => {
                let (s, c) = yaw.sin_cos();
                let [hx, hy, hz] = half_extents;
                let perimeter = [([-hx, -hy], [hx, -hy]), ([hx, -hy], [hx, hy]), ([hx, hy], [-hx, hy]), ([-hx, hy], [-hx, -hy])];
                for z in rings(center[2] - hz, center[2] + hz) {
                    for (a, b) in perimeter {
                        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
                        let n = ((len / step).ceil() as usize).max(1);
                        for k in 0..n {
                            let u = k as f32 / n as f32;
                            let (lx, ly) = (a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u);
                            pts.push([center[0] + c * lx - s * ly, center[1] + s * lx + c * ly, z]);
                        }
                    }
                }
            }
            Obstacle::Sphere { center, radius } => {
                // Fibonacci sphere.
                let n = ((4.0 * std::f32::consts::PI * radius * radius / (step * step)).ceil() as usize).max(12);
                let golden = std::f32::consts::PI * (3.0 - 5.0f32.sqrt());
                for k in 0..n {
                    let z = 1.0 - 2.0 * (k as f32 + 0.5) / n as f32;
                    let r = (1.0 - z * z).max(0.0).sqrt();
                    let a = golden * k as f32;
                    let p = [center[0] + radius * r * a.cos(), center[1] + radius * r * a.sin(), center[2] + radius * z];
                    if p[2] >= 0.0 && p[2] <= top {
                        pts.push(p);
                    }
                }
            }
        }
    }
    pts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mission() -> Mission {
        let text = crate::mission::MINIMAL.replace("name = \"t\"", "name = \"unit_forest\"\nepisodes = 2");
        Mission::from_toml(&text).unwrap()
    }

    #[test]
    fn same_seed_same_scene_bytes() {
        let m = mission();
        let a = serde_json::to_vec(&generate_episode(&m, 1).unwrap()).unwrap();
        let b = serde_json::to_vec(&generate_episode(&m, 1).unwrap()).unwrap();
        assert_eq!(a, b);
        let mut m2 = m.clone();
        m2.episode_seed = 7;
        assert_ne!(a, serde_json::to_vec(&generate_episode(&m2, 1).unwrap()).unwrap());
    }

    #[test]
    fn target_route_is_clear_and_long_enough() {
        let m = mission();
        let s = generate_episode(&m, 0).unwrap();
        s.validate().unwrap();
        let field = ObstacleField::new(&s.obstacles);
        for p in &s.target.positions {
            assert!(field.distance(&Vec3::from(*p), 5.0) >= m.target.clearance - 1e-3);
        }
        assert_eq!(s.target.positions.len(), 15 + 100 + 64 + 1);
        assert!((s.target.t0 + 3.0).abs() < 1e-5);
        assert!(!field.collides(&Vec3::from(s.uav_start.position), m.uav.radius));
        let d = (Vec3::from(s.uav_start.position) - s.target.pos(s.target.index_at(0.0))).norm();
        assert!(d > 1.0 && d <= m.uav.start_behind + 0.5, "start distance {d}");
    }

    fn v2(name: &str, density: f32) -> Mission {
        let text = crate::mission::tests::v2_text().replace("name = \"t\"", &format!("name = \"{name}\"\nepisodes = 3")).replace("density = 0.05", &format!("density = {density}"));
        Mission::from_toml(&text).unwrap()
    }

    #[test]
    fn v2_scenes_spread_the_start_and_move_the_target_agilely() {
        let m = v2("unit_v2", 0.1);
        let g = generate_group(&m).unwrap();
        assert!(g.skipped.is_empty(), "{:?}", g.skipped);
        let mut stopped = 0;
        let mut fast = 0;
        for s in &g.scenes {
            let field = ObstacleField::new(&s.obstacles);
            for p in &s.target.positions {
                assert!(field.distance(&Vec3::from(*p), 5.0) >= m.target.clearance - 1e-3);
            }
            let start = Vec3::from(s.uav_start.position);
            let d = (start - s.target.pos(s.target.index_at(0.0))).norm();
            assert!((3.0 - 1e-3..=10.0 + 1e-3).contains(&d), "start distance {d}");
            assert!(!field.collides(&start, m.uav.radius + START_CLEARANCE - 1e-3));
            for w in s.target.positions.windows(2) {
                let v = (Vec3::from(w[1]) - Vec3::from(w[0])).norm() / s.dt;
                assert!(v <= 7.0 + 0.05, "target speed {v} above agility.max_speed");
                stopped += (v < 0.05) as usize;
                fast += (v > 4.0) as usize;
            }
        }
        assert!(stopped > 0 && fast > 0, "no stop ({stopped}) or no sprint above the UAV's 4 m/s ({fast})");
    }

    #[test]
    fn a_shared_motion_stream_pairs_the_groups() {
        // Without obstacles the route depends on the motion draws only: groups that share a stream
        // get the same target and start, groups with their own streams do not.
        let (a, b) = (v2("pair_a", 0.0), v2("pair_b", 0.0));
        let (sa, sb) = (generate_episode(&a, 1).unwrap(), generate_episode(&b, 1).unwrap());
        assert_eq!((&sa.target, &sa.uav_start), (&sb.target, &sb.uav_start));
        let mut own = b.clone();
        own.target.motion_stream = None;
        assert_ne!(generate_episode(&own, 1).unwrap().target, sa.target);
    }

    #[test]
    fn json_roundtrip_and_unknown_field_refused() {
        let s = generate_episode(&mission(), 0).unwrap();
        let text = serde_json::to_string(&s).unwrap();
        let back: Scene = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        let bad = text.replacen("\"uav_radius\"", "\"uav_radus\"", 1);
        let err = serde_json::from_str::<Scene>(&bad).unwrap_err().to_string();
        assert!(err.contains("uav_radus"), "{err}");
    }

    #[test]
    fn surface_cloud_lies_on_surfaces() {
        let obs = [Obstacle::Cylinder { center: [1.0, 2.0], radius: 0.4, z_min: 0.0, z_max: 3.0 }];
        let pts = surface_cloud(&obs, 0.2, 6.0);
        assert!(!pts.is_empty());
        for p in pts {
            let r = ((p[0] - 1.0).powi(2) + (p[1] - 2.0).powi(2)).sqrt();
            assert!((r - 0.4).abs() < 1e-4 && p[2] <= 3.0);
        }
    }
}
