//! Mission files: strict TOML (`deny_unknown_fields`), explicit defaults, validation that names the field.
//!
//! One mission = one benchmark group (e.g. `id_forest_medium`): how its obstacles, target and UAV are
//! generated, and the rollout protocol. Every number is documented in mission_configs/README.md.
use fafp_types::error::{CoreError, Result};
use fafp_types::protocol::{ReplanSetup, Rollout};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    /// Group name, e.g. `id_forest_medium`.
    pub name: String,
    /// `id` or `ood`.
    pub split: Split,
    /// Effective episodes in this group (after skips).
    #[serde(default = "d_episodes")]
    pub episodes: usize,
    /// Episode seed (the paper's 123).
    #[serde(default = "d_episode_seed")]
    pub episode_seed: u64,
    /// Noise seed (the paper's 0): obstacle sub-sampling ties and flow-sampler noise.
    #[serde(default)]
    pub noise_seed: u64,
    /// Candidates tried before the group is declared unbuildable.
    #[serde(default = "d_max_candidates")]
    pub max_candidates: usize,
    pub arena: Arena,
    pub obstacles: Obstacles,
    pub target: Target,
    pub uav: Uav,
    #[serde(default)]
    pub rollout: Rollout,
    /// How the planner perceives obstacles (default: the v1 all-round exact surface cloud).
    #[serde(default)]
    pub sensing: Sensing,
}

/// Obstacle perception model of the benchmark rollout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensingModel {
    /// Every obstacle surface sample within `rollout.r_obs`, in all directions, nothing occluded (v1).
    AllRound,
    /// A forward lidar: beams on an azimuth × elevation grid around the heading, first hit on the
    /// true geometry (occlusion), range `rollout.r_obs`; scans of the last `memory_s` are kept.
    Lidar,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensing {
    #[serde(default = "d_sensing_model")]
    pub model: SensingModel,
    /// Horizontal field of view (deg), centred on the heading: where the vehicle flies, as
    /// `companion run` yaws (`rollout::sensor_heading`).
    #[serde(default = "d_hfov")]
    pub hfov_deg: f32,
    /// Elevation range (deg) of the beams.
    #[serde(default = "d_vfov")]
    pub vfov_deg: [f32; 2],
    #[serde(default = "d_h_beams")]
    pub h_beams: usize,
    #[serde(default = "d_v_beams")]
    pub v_beams: usize,
    /// Scans older than this (s) are forgotten; one scan is taken per replan.
    #[serde(default = "d_memory")]
    pub memory_s: f32,
}

impl Default for Sensing {
    fn default() -> Self {
        Sensing { model: d_sensing_model(), hfov_deg: d_hfov(), vfov_deg: d_vfov(), h_beams: d_h_beams(), v_beams: d_v_beams(), memory_s: d_memory() }
    }
}

/// Target agility (v2): stop-and-go, sprints and doubling back. Absent = the v1 smooth target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Agility {
    /// Expected stops per 100 m of route; each stop lasts U(`stop_s`) seconds at zero speed.
    pub stops_per_100m: f32,
    pub stop_s: [f32; 2],
    /// Expected sprints per 100 m; a sprint multiplies the nominal speed by U(`sprint_factor`) over
    /// U(`sprint_length_m`) metres of route, capped at `max_speed`.
    pub sprints_per_100m: f32,
    pub sprint_factor: [f32; 2],
    pub sprint_length_m: [f32; 2],
    /// Absolute target speed cap (m/s).
    pub max_speed: f32,
    /// Probability that a route waypoint lies behind the previous one (the target doubles back),
    /// by U(`double_back_m`) metres along x.
    pub double_back: f32,
    pub double_back_m: [f32; 2],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Id,
    Ood,
}

impl Split {
    pub fn as_str(&self) -> &'static str {
        match self {
            Split::Id => "id",
            Split::Ood => "ood",
        }
    }
}

/// The arena: x along the route, y across it. Its length follows from the target speed and the
/// episode duration so that a faster target gets a longer forest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arena {
    /// Width across the route (m).
    pub width: f32,
    /// Arena length = `length_factor` · nominal speed · (track duration + 2 s lead).
    #[serde(default = "d_length_factor")]
    pub length_factor: f32,
    /// Extra forest beyond the route ends (m).
    #[serde(default = "d_margin")]
    pub margin: f32,
    /// Grid resolution of the target-route search (m).
    #[serde(default = "d_grid")]
    pub grid: f32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// Uniform random positions with a minimum spacing (ID forests).
    Uniform,
    /// Gaussian clusters of obstacles with open space between them.
    Clustered,
    /// Rows across the route with occasional gaps.
    Rows,
    /// Dense field with a few narrow gaps/lanes.
    Gap,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeMix {
    #[serde(default)]
    pub cylinder: f64,
    #[serde(default, rename = "box")]
    pub box_: f64,
    #[serde(default)]
    pub wall: f64,
    #[serde(default)]
    pub sphere: f64,
    #[serde(default)]
    pub blob: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacles {
    /// Layouts drawn per episode (uniformly among those listed).
    pub layouts: Vec<Layout>,
    /// Obstacles per square metre of arena.
    pub density: f32,
    /// Minimum centre-to-centre footprint gap (surface to surface), m.
    #[serde(default = "d_min_gap")]
    pub min_gap: f32,
    /// Relative weights of the primitive kinds.
    pub shapes: ShapeMix,
    /// Tree/pole radius range (m).
    #[serde(default = "d_cyl_radius")]
    pub cylinder_radius: [f32; 2],
    /// Obstacle height range (m) for cylinders, boxes and walls.
    #[serde(default = "d_height")]
    pub height: [f32; 2],
    /// Box half-size range (m).
    #[serde(default = "d_box_half")]
    pub box_half: [f32; 2],
    /// Wall length range (m) and thickness (m).
    #[serde(default = "d_wall_length")]
    pub wall_length: [f32; 2],
    #[serde(default = "d_wall_thickness")]
    pub wall_thickness: f32,
    /// Sphere / blob-lobe radius range (m).
    #[serde(default = "d_sphere_radius")]
    pub sphere_radius: [f32; 2],
    /// Surface-cloud sample spacing (m).
    #[serde(default = "d_surface_step")]
    pub surface_step: f32,
    /// Surface cloud is sampled up to this height (m).
    #[serde(default = "d_surface_top")]
    pub surface_top: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    /// Nominal target speed range (m/s), drawn per episode.
    pub speed: [f32; 2],
    /// Target altitude (m); the UAV flies at the same altitude.
    #[serde(default = "d_altitude")]
    pub altitude: f32,
    /// Minimum clearance from the target path to any obstacle surface (m).
    #[serde(default = "d_target_clearance")]
    pub clearance: f32,
    /// Route waypoint spacing along x (m) and lateral spread (fraction of half-width).
    #[serde(default = "d_leg")]
    pub leg_length: f32,
    #[serde(default = "d_lateral")]
    pub lateral_spread: f32,
    /// Lateral-acceleration limit used to slow down in turns (m/s²).
    #[serde(default = "d_lat_acc")]
    pub max_lateral_accel: f32,
    /// Along-path acceleration limit of the speed profile (m/s²).
    #[serde(default = "d_long_acc")]
    pub max_longitudinal_accel: f32,
    /// Route search: step costs rise while clearance is below `clearance + route_comfort` (m); a
    /// small value lets the route take narrow gaps instead of open corridors.
    #[serde(default = "d_comfort")]
    pub route_comfort: f32,
    /// Amplitude of the slow sinusoidal speed variation (fraction of the nominal speed).
    #[serde(default = "d_speed_wave")]
    pub speed_wave: f32,
    /// Groups naming the same stream draw the target's speed, route waypoints, speed events and the
    /// UAV start from one random stream per candidate (common random numbers): their episodes differ
    /// only in the obstacles. Absent = one stream per group (v1).
    #[serde(default)]
    pub motion_stream: Option<String>,
    /// Push a smoothed route that cut into an obstacle back out to the clearance, instead of
    /// skipping the candidate.
    #[serde(default)]
    pub repair_route: bool,
    #[serde(default)]
    pub agility: Option<Agility>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Uav {
    /// Hard-collision radius of the UAV (m).
    #[serde(default = "d_uav_radius")]
    pub radius: f32,
    /// Start distance behind the target along its path (m); used when `start_distance` is absent.
    #[serde(default = "d_start_behind")]
    pub start_behind: f32,
    /// Start at U(`start_distance`) metres (straight line) from the target's t = 0 position, at a
    /// bearing of U(`start_bearing_deg`) (either side, 0 = straight behind the target's heading).
    #[serde(default)]
    pub start_distance: Option<[f32; 2]>,
    #[serde(default)]
    pub start_bearing_deg: [f32; 2],
    /// Speed and acceleration limits the planners respect (m/s, m/s²).
    pub max_speed: f32,
    #[serde(default = "d_max_accel")]
    pub max_accel: f32,
    /// Allowed altitude band (m).
    #[serde(default = "d_alt_band")]
    pub altitude_band: [f32; 2],
}

fn d_episodes() -> usize { 50 }
fn d_episode_seed() -> u64 { 123 }
fn d_max_candidates() -> usize { 200 }
fn d_margin() -> f32 { 15.0 }
fn d_length_factor() -> f32 { 1.1 }
fn d_long_acc() -> f32 { 1.0 }
fn d_comfort() -> f32 { 1.2 }
fn d_speed_wave() -> f32 { 0.1 }
fn d_sensing_model() -> SensingModel { SensingModel::AllRound }
fn d_hfov() -> f32 { 90.0 }
fn d_vfov() -> [f32; 2] { [-15.0, 15.0] }
fn d_h_beams() -> usize { 64 }
fn d_v_beams() -> usize { 8 }
fn d_memory() -> f32 { 2.4 }
fn d_grid() -> f32 { 0.25 }
fn d_min_gap() -> f32 { 0.6 }
fn d_cyl_radius() -> [f32; 2] { [0.2, 0.5] }
fn d_height() -> [f32; 2] { [6.0, 12.0] }
fn d_box_half() -> [f32; 2] { [0.3, 1.0] }
fn d_wall_length() -> [f32; 2] { [3.0, 8.0] }
fn d_wall_thickness() -> f32 { 0.3 }
fn d_sphere_radius() -> [f32; 2] { [0.4, 1.0] }
fn d_surface_step() -> f32 { 0.2 }
fn d_surface_top() -> f32 { 6.0 }
fn d_altitude() -> f32 { 2.5 }
fn d_target_clearance() -> f32 { 0.9 }
fn d_leg() -> f32 { 18.0 }
fn d_lateral() -> f32 { 0.6 }
fn d_lat_acc() -> f32 { 2.0 }
fn d_uav_radius() -> f32 { fafp_types::protocol::DEFAULT_RADIUS_M }
fn d_start_behind() -> f32 { 4.0 }
fn d_max_accel() -> f32 { 5.0 }
fn d_alt_band() -> [f32; 2] { [1.0, 6.0] }

fn field_err(field: &str, reason: impl Into<String>) -> CoreError {
    CoreError::MissionField { field: field.to_string(), reason: reason.into() }
}

fn positive(field: &str, v: f32) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(field_err(field, format!("must be a finite number > 0, got {v}")))
    }
}

fn non_negative(field: &str, v: f32) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(field_err(field, format!("must be a finite number >= 0, got {v}")))
    }
}

fn range(field: &str, r: [f32; 2]) -> Result<()> {
    if r.iter().all(|x| x.is_finite() && *x > 0.0) && r[0] <= r[1] {
        Ok(())
    } else {
        Err(field_err(field, format!("must be [lo, hi] with 0 < lo <= hi, got {r:?}")))
    }
}

fn count(field: &str, v: usize) -> Result<()> {
    if v > 0 {
        Ok(())
    } else {
        Err(field_err(field, "must be >= 1, got 0"))
    }
}

impl Mission {
    /// What each replan of this mission needs: its protocol, the UAV's limits and radius, the
    /// target's altitude as the following altitude, the noise seed.
    pub fn replan_setup(&self) -> ReplanSetup {
        ReplanSetup {
            rollout: self.rollout.clone(),
            radius: self.uav.radius,
            max_speed: self.uav.max_speed,
            max_accel: self.uav.max_accel,
            altitude_band: self.uav.altitude_band,
            altitude: self.target.altitude,
            noise_seed: self.noise_seed,
        }
    }

    /// Parse and validate a mission from TOML text.
    pub fn from_toml(text: &str) -> Result<Mission> {
        let m: Mission = toml::from_str(text).map_err(|e| CoreError::MissionParse(e.to_string()))?;
        m.validate()?;
        Ok(m)
    }

    pub fn validate(&self) -> Result<()> {
        if self.name.trim().is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(field_err("name", "must be non-empty ASCII letters, digits, '_' or '-'"));
        }
        count("episodes", self.episodes)?;
        if self.max_candidates < self.episodes {
            return Err(field_err("max_candidates", "must be >= episodes"));
        }
        positive("arena.width", self.arena.width)?;
        non_negative("arena.margin", self.arena.margin)?;
        positive("arena.grid", self.arena.grid)?;
        if !(self.arena.length_factor.is_finite() && self.arena.length_factor >= 1.0) {
            return Err(field_err("arena.length_factor", format!("must be >= 1.0, got {}", self.arena.length_factor)));
        }
        if self.arena.grid > 1.0 {
            return Err(field_err("arena.grid", "must be <= 1.0 m"));
        }
        let o = &self.obstacles;
        if o.layouts.is_empty() {
            return Err(field_err("obstacles.layouts", "must list at least one layout"));
        }
        non_negative("obstacles.density", o.density)?;
        if o.density > 1.0 {
            return Err(field_err("obstacles.density", format!("{} obstacles/m² is not a flyable scene (max 1.0)", o.density)));
        }
        non_negative("obstacles.min_gap", o.min_gap)?;
        let w = [o.shapes.cylinder, o.shapes.box_, o.shapes.wall, o.shapes.sphere, o.shapes.blob];
        if w.iter().any(|x| !x.is_finite() || *x < 0.0) || w.iter().sum::<f64>() <= 0.0 {
            return Err(field_err("obstacles.shapes", "weights must be >= 0 with a positive sum"));
        }
        range("obstacles.cylinder_radius", o.cylinder_radius)?;
        range("obstacles.height", o.height)?;
        range("obstacles.box_half", o.box_half)?;
        range("obstacles.wall_length", o.wall_length)?;
        positive("obstacles.wall_thickness", o.wall_thickness)?;
        range("obstacles.sphere_radius", o.sphere_radius)?;
        positive("obstacles.surface_step", o.surface_step)?;
        if o.surface_step < 0.05 {
            return Err(field_err("obstacles.surface_step", "must be >= 0.05 m"));
        }
        positive("obstacles.surface_top", o.surface_top)?;
        let t = &self.target;
        range("target.speed", t.speed)?;
        positive("target.altitude", t.altitude)?;
        non_negative("target.clearance", t.clearance)?;
        positive("target.leg_length", t.leg_length)?;
        non_negative("target.lateral_spread", t.lateral_spread)?;
        if t.lateral_spread > 1.0 {
            return Err(field_err("target.lateral_spread", "must be <= 1.0 (fraction of the half-width)"));
        }
        positive("target.max_lateral_accel", t.max_lateral_accel)?;
        positive("target.max_longitudinal_accel", t.max_longitudinal_accel)?;
        positive("target.route_comfort", t.route_comfort)?;
        non_negative("target.speed_wave", t.speed_wave)?;
        if t.speed_wave >= 0.5 {
            return Err(field_err("target.speed_wave", "must be < 0.5"));
        }
        if let Some(a) = &t.agility {
            non_negative("target.agility.stops_per_100m", a.stops_per_100m)?;
            range("target.agility.stop_s", a.stop_s)?;
            non_negative("target.agility.sprints_per_100m", a.sprints_per_100m)?;
            range("target.agility.sprint_factor", a.sprint_factor)?;
            range("target.agility.sprint_length_m", a.sprint_length_m)?;
            positive("target.agility.max_speed", a.max_speed)?;
            if a.max_speed < t.speed[1] {
                return Err(field_err("target.agility.max_speed", "must be >= the upper nominal speed (target.speed)"));
            }
            if !(a.double_back.is_finite() && (0.0..=0.5).contains(&a.double_back)) {
                return Err(field_err("target.agility.double_back", format!("must be a probability in [0, 0.5], got {}", a.double_back)));
            }
            range("target.agility.double_back_m", a.double_back_m)?;
        }
        let u = &self.uav;
        positive("uav.radius", u.radius)?;
        non_negative("uav.start_behind", u.start_behind)?;
        if let Some(d) = u.start_distance {
            range("uav.start_distance", d)?;
        }
        let b = u.start_bearing_deg;
        if !(b.iter().all(|x| x.is_finite() && (0.0..=180.0).contains(x)) && b[0] <= b[1]) {
            return Err(field_err("uav.start_bearing_deg", format!("must be [lo, hi] with 0 <= lo <= hi <= 180, got {b:?}")));
        }
        positive("uav.max_speed", u.max_speed)?;
        positive("uav.max_accel", u.max_accel)?;
        if !(u.altitude_band[0].is_finite() && u.altitude_band[1].is_finite() && u.altitude_band[0] < u.altitude_band[1]) {
            return Err(field_err("uav.altitude_band", "must be [lo, hi] with lo < hi"));
        }
        if t.altitude < u.altitude_band[0] || t.altitude > u.altitude_band[1] {
            return Err(field_err("target.altitude", "must lie inside uav.altitude_band"));
        }
        let r = &self.rollout;
        count("rollout.horizon", r.horizon)?;
        positive("rollout.dt", r.dt)?;
        count("rollout.history", r.history)?;
        count("rollout.k_exec", r.k_exec)?;
        if r.k_exec > r.horizon {
            return Err(field_err("rollout.k_exec", "must be <= rollout.horizon"));
        }
        positive("rollout.r_obs", r.r_obs)?;
        count("rollout.obs_samples", r.obs_samples)?;
        count("rollout.max_replans", r.max_replans)?;
        positive("rollout.track_tolerance", r.track_tolerance)?;
        positive("rollout.check_step", r.check_step)?;
        count("rollout.futures", r.futures)?;
        let sn = &self.sensing;
        if !(sn.hfov_deg.is_finite() && sn.hfov_deg > 0.0 && sn.hfov_deg <= 360.0) {
            return Err(field_err("sensing.hfov_deg", format!("must be in (0, 360], got {}", sn.hfov_deg)));
        }
        let v = sn.vfov_deg;
        if !(v.iter().all(|x| x.is_finite() && (-90.0..=90.0).contains(x)) && v[0] < v[1]) {
            return Err(field_err("sensing.vfov_deg", format!("must be [lo, hi] with -90 <= lo < hi <= 90, got {v:?}")));
        }
        if sn.h_beams < 2 || sn.h_beams > 4096 {
            return Err(field_err("sensing.h_beams", format!("must be in [2, 4096], got {}", sn.h_beams)));
        }
        if sn.v_beams < 2 || sn.v_beams > 1024 {
            return Err(field_err("sensing.v_beams", format!("must be in [2, 1024], got {}", sn.v_beams)));
        }
        non_negative("sensing.memory_s", sn.memory_s)?;
        Ok(())
    }
}

/// The smallest valid mission: for unit tests and examples here and in the crates built on this one.
pub const MINIMAL: &str = r#"
name = "t"
split = "id"
[arena]
width = 30.0
[obstacles]
layouts = ["uniform"]
density = 0.05
shapes = { cylinder = 1.0 }
[target]
speed = [1.5, 2.5]
[uav]
max_speed = 4.0
"#;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    use super::MINIMAL as MIN;

    #[test]
    fn a_mission_replans_with_its_uav_limits_target_altitude_and_rollout() {
        let m = Mission::from_toml(MIN).unwrap();
        let r = m.replan_setup();
        assert_eq!((r.max_speed, r.max_accel, r.altitude_band, r.altitude, r.radius), (m.uav.max_speed, m.uav.max_accel, m.uav.altitude_band, m.target.altitude, m.uav.radius));
        assert_eq!((r.rollout.clone(), r.noise_seed), (m.rollout.clone(), m.noise_seed));
    }


    #[test]
    fn minimal_mission_gets_paper_defaults() {
        let m = Mission::from_toml(MIN).unwrap();
        assert_eq!((m.rollout.horizon, m.rollout.history, m.rollout.k_exec), (64, 16, 4));
        assert_eq!((m.rollout.obs_samples, m.rollout.max_replans, m.episode_seed), (256, 25, 123));
        assert!((m.rollout.duration() - 20.0).abs() < 1e-5);
    }

    #[test]
    fn typo_key_is_refused_with_its_name() {
        let text = MIN.replace("density = 0.05", "densty = 0.05");
        let err = Mission::from_toml(&text).unwrap_err().to_string();
        assert!(err.contains("densty"), "{err}");
        let text = MIN.replace("[uav]", "[uav]\nmax_sped = 3.0");
        let err = Mission::from_toml(&text).unwrap_err().to_string();
        assert!(err.contains("max_sped"), "{err}");
    }

    /// The v2 keys on top of [`MIN`].
    pub const V2: &str = r#"
[target.agility]
stops_per_100m = 1.0
stop_s = [1.0, 3.0]
sprints_per_100m = 3.0
sprint_factor = [1.7, 2.3]
sprint_length_m = [15.0, 40.0]
max_speed = 7.0
double_back = 0.15
double_back_m = [6.0, 14.0]
[sensing]
model = "lidar"
"#;

    pub fn v2_text() -> String {
        let uav = "[uav]\nmax_speed = 4.0\nstart_distance = [3.0, 10.0]\nstart_bearing_deg = [0.0, 90.0]\n";
        let base = MIN.replace("[uav]\nmax_speed = 4.0\n", uav).replace("width = 30.0\n", "width = 30.0\nlength_factor = 1.5\n").replace("[target]\n", "[target]\nclearance = 0.15\nrepair_route = true\nmotion_stream = \"unit\"\n");
        format!("{base}{V2}")
    }

    #[test]
    fn v2_keys_parse_and_v1_defaults_stay() {
        let m = Mission::from_toml(&v2_text()).unwrap();
        assert_eq!(m.sensing.model, SensingModel::Lidar);
        assert_eq!((m.sensing.hfov_deg, m.sensing.h_beams, m.sensing.v_beams), (90.0, 64, 8));
        assert_eq!(m.uav.start_distance, Some([3.0, 10.0]));
        assert_eq!(m.target.agility.as_ref().map(|a| a.max_speed), Some(7.0));
        let v1 = Mission::from_toml(MIN).unwrap();
        assert_eq!(v1.sensing.model, SensingModel::AllRound);
        assert!(v1.target.agility.is_none() && v1.uav.start_distance.is_none() && v1.target.motion_stream.is_none() && !v1.target.repair_route);
        assert_eq!((v1.target.route_comfort, v1.target.max_longitudinal_accel, v1.arena.length_factor), (1.2, 1.0, 1.1));
    }

    #[test]
    fn bad_v2_values_name_the_field() {
        for (from, to, field) in [
            ("double_back = 0.15", "double_back = 0.9", "target.agility.double_back"),
            ("max_speed = 7.0", "max_speed = 2.0", "target.agility.max_speed"),
            ("model = \"lidar\"", "model = \"lidar\"\nhfov_deg = 0.0", "sensing.hfov_deg"),
            ("model = \"lidar\"", "model = \"lidar\"\nv_beams = 1", "sensing.v_beams"),
            ("start_bearing_deg = [0.0, 90.0]", "start_bearing_deg = [0.0, 200.0]", "uav.start_bearing_deg"),
        ] {
            let text = v2_text().replace(from, to);
            assert_ne!(text, v2_text(), "{from}");
            let err = Mission::from_toml(&text).unwrap_err().to_string();
            assert!(err.contains(field), "{field}: {err}");
        }
        let err = Mission::from_toml(&v2_text().replace("\"lidar\"", "\"radar\"")).unwrap_err().to_string();
        assert!(err.contains("radar"), "{err}");
    }

    #[test]
    fn impossible_values_name_the_field() {
        let err = Mission::from_toml(&MIN.replace("density = 0.05", "density = -0.1")).unwrap_err().to_string();
        assert!(err.contains("obstacles.density"), "{err}");
        let err = Mission::from_toml(&format!("{MIN}[rollout]\nhorizon = 0\n")).unwrap_err().to_string();
        assert!(err.contains("rollout.horizon"), "{err}");
        let err = Mission::from_toml(&MIN.replace("speed = [1.5, 2.5]", "speed = [2.5, 1.5]")).unwrap_err().to_string();
        assert!(err.contains("target.speed"), "{err}");
    }
}
