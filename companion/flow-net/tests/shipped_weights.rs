//! The weights shipped in `weights/` load and give finite, deterministic plans (no retraining in CI).
mod common;
use fafp_types::planner::Planner;
use fafp_flow_net::planner::{weights_dir, FlowPlanner, PLANNER_NAMES};

#[test]
fn shipped_weights_plan_finitely_and_deterministically() {
    let dir = weights_dir();
    for name in PLANNER_NAMES {
        let mut p = FlowPlanner::load(name, &dir).unwrap_or_else(|e| panic!("{name}: {e}"));
        for seed in 0..3 {
            let s = common::scenario(seed, 64);
            let a = p.plan(&common::input(&s, 11 + seed)).unwrap();
            let b = p.plan(&common::input(&s, 11 + seed)).unwrap();
            assert_eq!(a.len(), 64);
            assert!(
                a.iter().all(|q| q.iter().all(|v| v.is_finite())),
                "{name}: non-finite plan"
            );
            assert_eq!(a, b, "{name}: not deterministic");
            // Sanity: a following plan stays within the 12.8 s reach of a 4 m/s UAV.
            assert!(
                a.iter().all(|q| q.norm() < 80.0),
                "{name}: plan leaves the local area"
            );
        }
    }
}

/// The opt-in paper-size adapter (`weights/paper/`, F16) loads and plans finitely and deterministically.
#[test]
fn shipped_paper_preset_plans_finitely_and_deterministically() {
    let dir = weights_dir().join("paper");
    let mut p = FlowPlanner::load("flow-adapter", &dir).unwrap_or_else(|e| panic!("weights/paper: {e}"));
    let s = common::scenario(1, 64);
    let a = p.plan(&common::input(&s, 12)).unwrap();
    assert_eq!(a, p.plan(&common::input(&s, 12)).unwrap(), "not deterministic");
    assert!(a.len() == 64 && a.iter().all(|q| q.iter().all(|v| v.is_finite()) && q.norm() < 80.0));
}
