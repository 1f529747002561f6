//! # fafp-expert — expert demonstrations for the learned planners (paper, Appendix "Implementation and Training
//! Details": aligned records from four OMPL-style geometric planners, only successful ones used).
//!
//! Pipeline for one UAV state (see [`follow`]): via-points 2 m behind the target's *true* future
//! every 16 steps → a geometric path through them with RRT*, RRTConnect, BIT* or PRM* under a
//! clearance margin ([`space`]) → shortcutting and corner cutting ([`smooth`]) → time
//! parameterisation into H = 64 waypoints at Δt = 0.2 s that respect the mission's speed and
//! acceleration limits ([`timing`]) → a dense re-check of the final waypoints. [`episode`] samples
//! the UAV states along a closed-loop rollout of the expert itself and builds the planner input
//! exactly as the benchmark does; [`dataset`] defines the training scene pool and its split.
//!
//! Why the planners are written here and not taken from OMPL: no OMPL binding installs from
//! crates.io (OMPL is C++; its only packaged binding is a Python wheel), and a Python detour would
//! be slow and would break the single-binary, seed-deterministic pipeline. The implementations
//! follow the OMPL algorithms (RRTstar, RRTConnect, BITstar, PRMstar) with our [`fafp_types::rng::Rng`]
//! and iteration budgets instead of wall-clock limits, so a record depends only on its seed.
pub mod bitstar;
pub mod dataset;
pub mod episode;
pub mod follow;
pub mod prmstar;
pub mod rrtconnect;
pub mod rrtstar;
pub mod smooth;
pub mod space;
pub mod timing;

use fafp_types::rng::Rng;
use fafp_types::Vec3;
use space::Space;

/// The four expert planners.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlannerKind {
    RrtStar,
    RrtConnect,
    BitStar,
    PrmStar,
}

impl PlannerKind {
    pub const ALL: [PlannerKind; 4] = [PlannerKind::RrtStar, PlannerKind::RrtConnect, PlannerKind::BitStar, PlannerKind::PrmStar];

    /// Name used on the command line and in records.
    pub fn name(&self) -> &'static str {
        match self {
            PlannerKind::RrtStar => "rrtstar",
            PlannerKind::RrtConnect => "rrtconnect",
            PlannerKind::BitStar => "bitstar",
            PlannerKind::PrmStar => "prmstar",
        }
    }

    pub fn from_name(s: &str) -> Option<PlannerKind> {
        PlannerKind::ALL.into_iter().find(|k| k.name() == s)
    }

    /// A fresh planner of this kind with the default budgets.
    pub fn make(&self) -> Box<dyn GeometricPlanner> {
        match self {
            PlannerKind::RrtStar => Box::new(rrtstar::RrtStar::default()),
            PlannerKind::RrtConnect => Box::new(rrtconnect::RrtConnect::default()),
            PlannerKind::BitStar => Box::new(bitstar::BitStar::default()),
            PlannerKind::PrmStar => Box::new(prmstar::PrmStar::default()),
        }
    }
}

/// A geometric planner: a collision-free polyline from `start` to `goal` (both included) or None.
pub trait GeometricPlanner {
    fn solve(&mut self, space: &Space, start: &Vec3, goal: &Vec3, rng: &mut Rng) -> Option<Vec<Vec3>>;

    /// Paths through `points[0] → points[1] → …`, one per leg. Single-query planners solve each leg
    /// in its own space; PRM* overrides this to answer every leg from one roadmap.
    fn solve_legs(&mut self, spaces: &[Space], points: &[Vec3], rng: &mut Rng) -> Option<Vec<Vec<Vec3>>> {
        points.windows(2).zip(spaces).map(|(w, s)| self.solve(s, &w[0], &w[1], rng)).collect()
    }
}

/// Walk parent pointers from `node` back to the root and return the points root → node.
pub(crate) fn trace_back(points: &[Vec3], parent: &[usize], node: usize) -> Vec<Vec3> {
    let mut out = vec![points[node]];
    let mut n = node;
    while parent[n] != usize::MAX {
        n = parent[n];
        out.push(points[n]);
        if out.len() > points.len() {
            break; // a parent cycle would be a bug; never loop forever on it
        }
    }
    out.reverse();
    out
}

#[cfg(test)]
pub(crate) mod test_scenes;
