//! RRTConnect (Kuffner & LaValle 2000): two trees, one from each end, alternately extended toward
//! a random sample and greedily connected to each other. Not asymptotically optimal; the first
//! solution is returned and left to the shortcutting of [`super::smooth`], as OMPL's
//! path simplifier does.
use super::space::{nearest, steer, Space};
use super::{trace_back, GeometricPlanner};
use fafp_types::rng::Rng;
use fafp_types::Vec3;

pub struct RrtConnect {
    /// Steering range η (m).
    pub range: f32,
    pub max_iterations: usize,
}

impl Default for RrtConnect {
    fn default() -> Self {
        RrtConnect { range: 1.5, max_iterations: 3000 }
    }
}

struct Tree {
    pts: Vec<Vec3>,
    parent: Vec<usize>,
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

impl Tree {
    fn new(root: Vec3) -> Self {
        Tree { pts: vec![root], parent: vec![usize::MAX] }
    }

    fn extend(&mut self, space: &Space, target: &Vec3, range: f32) -> Extend {
        let i = nearest(&self.pts, target);
        let q = steer(&self.pts[i], target, range);
        if !space.motion_valid(&self.pts[i], &q) {
            return Extend::Trapped;
        }
        self.pts.push(q);
        self.parent.push(i);
        let k = self.pts.len() - 1;
        if (q - target).norm() < 1e-6 {
            Extend::Reached(k)
        } else {
            Extend::Advanced(k)
        }
    }
}

impl GeometricPlanner for RrtConnect {
    fn solve(&mut self, space: &Space, start: &Vec3, goal: &Vec3, rng: &mut Rng) -> Option<Vec<Vec3>> {
        if !space.is_valid(start) || !space.is_valid(goal) {
            return None;
        }
        if space.motion_valid(start, goal) {
            return Some(vec![*start, *goal]);
        }
        let mut trees = [Tree::new(*start), Tree::new(*goal)];
        // `a` is the tree extended toward the sample this iteration; the other one connects.
        let mut a = 0usize;
        for _ in 0..self.max_iterations {
            let x_rand = space.sample_uniform(rng);
            let b = 1 - a;
            let new = match trees[a].extend(space, &x_rand, self.range) {
                Extend::Trapped => {
                    a = b;
                    continue;
                }
                Extend::Advanced(k) | Extend::Reached(k) => k,
            };
            let q = trees[a].pts[new];
            let joined = loop {
                match trees[b].extend(space, &q, self.range) {
                    Extend::Trapped => break None,
                    Extend::Advanced(_) => {}
                    Extend::Reached(k) => break Some(k),
                }
            };
            if let Some(kb) = joined {
                let half_a = trace_back(&trees[a].pts, &trees[a].parent, new);
                let mut half_b = trace_back(&trees[b].pts, &trees[b].parent, kb);
                half_b.reverse();
                // half_a ends and half_b starts at the same meeting point.
                let mut path = half_a;
                path.extend(half_b.into_iter().skip(1));
                if a == 1 {
                    path.reverse();
                }
                return Some(path);
            }
            a = b;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_scenes::check_planner;

    #[test]
    fn finds_collision_free_paths_deterministically() {
        check_planner(&mut || Box::new(RrtConnect::default()));
    }
}
