//! The rollout protocol end to end on small generated scenes: lengths, determinism, collision
//! accounting, and bad planners counted as failures rather than crashes.
use fafp_bench::metrics::episode_metrics;
use fafp_bench::mission::Mission;
use fafp_plan::planners;
use fafp_plan::predictor::ConstantVelocityPredictor;
use fafp_bench::rollout::{run_episode, EpisodeContext, FrozenClock, RolloutOptions};
use fafp_types::planner::{Planner, PlannerInput};
use fafp_bench::scene::generate_episode;
use fafp_types::{Result, Vec3};

fn mission(density: f32) -> Mission {
    Mission::from_toml(&format!(
        r#"
name = "protocol_test"
split = "id"
episodes = 3
[arena]
width = 30.0
[obstacles]
layouts = ["uniform"]
density = {density}
shapes = {{ cylinder = 1.0 }}
[target]
speed = [1.5, 2.5]
clearance = 0.75
[uav]
max_speed = 4.0
"#
    ))
    .unwrap()
}

struct NanPlanner;
impl Planner for NanPlanner {
    fn name(&self) -> &str {
        "nan"
    }
    fn plan(&mut self, input: &PlannerInput) -> Result<Vec<Vec3>> {
        Ok(vec![Vec3::new(f32::NAN, 0.0, 0.0); input.horizon])
    }
}

struct ShortPlanner;
impl Planner for ShortPlanner {
    fn name(&self) -> &str {
        "short"
    }
    fn plan(&mut self, _input: &PlannerInput) -> Result<Vec<Vec3>> {
        Ok(vec![Vec3::zeros(); 3])
    }
}

#[test]
fn protocol_shapes_are_the_papers() {
    let m = mission(0.06);
    let scene = generate_episode(&m, 0).unwrap();
    let ctx = EpisodeContext::new(&scene);
    let mut p = planners::make("future-mpc").unwrap();
    let res = run_episode(&ctx, &m, p.as_mut(), &ConstantVelocityPredictor::default(), &FrozenClock, RolloutOptions::default());
    // 25 replans × K_exec 4 executed states.
    assert_eq!(res.states.len(), 100);
    assert_eq!(res.collisions.len(), 100);
    assert_eq!(res.replan_seconds.len(), 25);
    assert_eq!(res.planner_failures, 0);
    // The target of the last executed state is the target at t = 20 s.
    assert_eq!(res.target[99], scene.target.pos(scene.target.index_at(20.0)));
}

#[test]
fn same_inputs_same_numbers() {
    let m = mission(0.1);
    let scene = generate_episode(&m, 1).unwrap();
    let ctx = EpisodeContext::new(&scene);
    let run = || {
        let mut p = planners::make("future-mpc").unwrap();
        let r = run_episode(&ctx, &m, p.as_mut(), &ConstantVelocityPredictor::default(), &FrozenClock, RolloutOptions::default());
        episode_metrics(&r, 0.2, 8.0)
    };
    assert_eq!(run(), run());
}

#[test]
fn nan_and_wrong_length_plans_are_episode_failures_not_crashes() {
    let m = mission(0.06);
    let scene = generate_episode(&m, 0).unwrap();
    let ctx = EpisodeContext::new(&scene);
    for planner in [&mut NanPlanner as &mut dyn Planner, &mut ShortPlanner] {
        let res = run_episode(&ctx, &m, planner, &ConstantVelocityPredictor::default(), &FrozenClock, RolloutOptions::default());
        assert_eq!(res.planner_failures, 25);
        assert!(res.first_failure.is_some());
        // Safe behaviour: hold at the start, every state finite.
        assert_eq!(res.states.len(), 100);
        assert!(res.states.iter().all(|p| (p - res.start).norm() < 1e-6));
    }
}

#[test]
fn direct_chase_collides_more_than_future_mpc_in_a_dense_forest() {
    // Difficulty calibration in miniature: three dense episodes.
    let m = mission(0.1);
    let (mut naive, mut mpc) = (0.0, 0.0);
    for e in 0..3 {
        let scene = generate_episode(&m, e).unwrap();
        let ctx = EpisodeContext::new(&scene);
        for (name, acc) in [("direct-chase", &mut naive), ("future-mpc", &mut mpc)] {
            let mut p = planners::make(name).unwrap();
            let r = run_episode(&ctx, &m, p.as_mut(), &ConstantVelocityPredictor::default(), &FrozenClock, RolloutOptions::default());
            *acc += episode_metrics(&r, 0.2, 8.0).cr;
        }
    }
    assert!(naive > mpc, "direct-chase CR {naive} vs future-mpc {mpc}");
}

/// Holds position and keeps the first future point of every replan's most confident hypothesis
/// (world frame).
struct FutureSpy(Vec<Vec3>);
impl Planner for FutureSpy {
    fn name(&self) -> &str {
        "spy"
    }
    fn plan(&mut self, input: &PlannerInput) -> Result<Vec<Vec3>> {
        let f = input.futures;
        self.0.push(input.frame.point_to_world(&f.hypotheses[f.best()][0]));
        Ok(vec![Vec3::zeros(); input.horizon])
    }
}

#[test]
fn oracle_futures_are_the_targets_true_future() {
    let m = mission(0.06);
    let scene = generate_episode(&m, 0).unwrap();
    let ctx = EpisodeContext::new(&scene);
    let run = |oracle: bool| {
        let mut spy = FutureSpy(vec![]);
        run_episode(&ctx, &m, &mut spy, &ConstantVelocityPredictor::default(), &FrozenClock, RolloutOptions { oracle_futures: oracle, ..Default::default() });
        spy.0
    };
    let (truth, cv) = (run(true), run(false));
    assert_eq!(truth.len(), 25);
    for (r, p) in truth.iter().enumerate() {
        let t = (r * m.rollout.k_exec) as f32 * m.rollout.dt;
        let want = scene.target.pos(scene.target.index_at(t) + 1);
        assert!((p - want).norm() < 1e-4, "replan {r}: {p:?} vs {want:?}");
    }
    assert!(truth.iter().zip(&cv).any(|(a, b)| (a - b).norm() > 1e-3), "the predictor's futures differ from the truth somewhere");
}

/// The trail guide: a wall of points at x = 3 from y = −5 to 5 hides the target, which went round
/// its north end; the guided observation's target is the newest trail sample in sight, by that end.
#[test]
fn the_trail_guide_plans_toward_the_last_trail_sample_in_sight() {
    use fafp_plan::local_points::PointIndex;
    use fafp_plan::observe::{observe, observe_guided};
    use fafp_types::vehicle::UavState;
    use fafp_plan::trail_guide::TrailGuide;
    let m = mission(0.0);
    let wall: Vec<[f32; 3]> = (0..=50).flat_map(|i| [2.0, 2.5, 3.0].map(|z| [3.0, -5.0 + 0.2 * i as f32, z])).collect();
    let cloud = PointIndex::new(&wall);
    // East along y = 6.5, then south behind the wall to (6, 0), at Δt spacing (1 m per sample).
    let mut trail: Vec<Vec3> = (0..6).map(|i| Vec3::new(1.0 + i as f32, 6.5, 2.5)).collect();
    trail.extend((1..=6).map(|i| Vec3::new(6.0, 6.5 - 1.1 * i as f32, 2.5)));
    let uav = UavState { position: Vec3::new(0.0, 0.0, 2.5), ..Default::default() };
    let guide = TrailGuide::new(m.rollout.dt, m.uav.radius, 5.0);
    let recent = &trail[trail.len() - m.rollout.history.min(trail.len())..];
    let plain = observe(&m.replan_setup(), &uav, 0.0, recent, &cloud);
    let (off, back_off) = observe_guided(&m.replan_setup(), &uav, 0.0, &trail, &cloud, None);
    assert_eq!((off.history.clone(), back_off), (plain.history.clone(), 0), "no guide: the plain observation");
    let (on, back) = observe_guided(&m.replan_setup(), &uav, 0.0, &trail, &cloud, Some(&guide));
    assert!(back > 0, "the target behind the wall is out of sight");
    let goal = on.frame.point_to_world(on.history.last().unwrap());
    assert!(goal.y > 5.0 + guide.clearance, "the guide is past the wall's end: {goal:?}");
    assert_eq!(on.history.len(), m.rollout.history);
    // In sight of a target on the near side, the guide changes nothing.
    let near: Vec<Vec3> = (0..4).map(|i| Vec3::new(-3.0 + 0.5 * i as f32, 1.0, 2.5)).collect();
    let (g, b) = observe_guided(&m.replan_setup(), &uav, 0.0, &near, &cloud, Some(&guide));
    assert_eq!((g.history, b), (observe(&m.replan_setup(), &uav, 0.0, &near, &cloud).history, 0));
}
