//! # fafp-bench — the benchmark environment
//!
//! The paper's fixed ID/OOD benchmark, pure and deterministic (no I/O, no clock of its own):
//!
//! | module | in | out |
//! |---|---|---|
//! | [`mission`] | mission TOML text | a validated [`mission::Mission`] (one benchmark group) |
//! | [`scene`] | mission + episode index | a deterministic [`scene::Scene`] (obstacles, target track, UAV start, surface cloud) |
//! | [`target_path`] | mission + obstacles | the target's route and its agile motion along it |
//! | [`geometry`] | obstacle primitives | hard-collision distance queries and ray casts (parry3d) |
//! | [`perception`] | scene + UAV pose | what the planner perceives: the all-round cloud or a forward lidar with occlusion |
//! | [`rollout`] | scene + planner + predictor + clock | executed states, per-replan records (the paper's protocol) |
//! | [`tracking`] | a plan | the plan flown through a model of PX4's loops (`--tracked`) |
//! | [`metrics`] | executed episodes | ADE, FDE, CR, jerk, STT@r, STR@r, time; bootstrap CIs |
//! | [`contact_diagnosis`] | executed episode + geometry | why each collided step touched |
//!
//! The methods come from fafp-plan (and the networks), every replan through `fafp_plan::observe`,
//! the same function flight calls.

pub mod contact_diagnosis;
pub mod geometry;
pub mod metrics;
pub mod mission;
pub mod perception;
pub mod rollout;
pub mod scene;
pub mod target_path;
pub mod tracking;
