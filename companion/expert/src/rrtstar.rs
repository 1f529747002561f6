//! RRT* (Karaman & Frazzoli 2011): RRT with best-parent selection and rewiring inside the shrinking
//! radius r = min(γ (ln n / n)^{1/d}, η). Keeps refining for `refine_iterations` after the first
//! solution (OMPL refines until its time limit; we use an iteration budget for determinism).
use super::space::{nearest, steer, unit_ball_measure, within, Space};
use super::{trace_back, GeometricPlanner};
use fafp_types::rng::Rng;
use fafp_types::Vec3;

pub struct RrtStar {
    /// Steering range η (m).
    pub range: f32,
    pub goal_bias: f64,
    pub max_iterations: usize,
    pub refine_iterations: usize,
}

impl Default for RrtStar {
    fn default() -> Self {
        RrtStar { range: 1.5, goal_bias: 0.05, max_iterations: 2500, refine_iterations: 250 }
    }
}

/// γ_RRT* for a free-space measure `mu` in `d` dimensions (with the usual 10 % safety factor).
pub fn gamma_rrt_star(mu: f32, d: usize) -> f32 {
    let df = d as f32;
    1.1 * 2.0 * (1.0 + 1.0 / df).powf(1.0 / df) * (mu / unit_ball_measure(d)).powf(1.0 / df)
}

impl GeometricPlanner for RrtStar {
    fn solve(&mut self, space: &Space, start: &Vec3, goal: &Vec3, rng: &mut Rng) -> Option<Vec<Vec3>> {
        if !space.is_valid(start) || !space.is_valid(goal) {
            return None;
        }
        if space.motion_valid(start, goal) {
            return Some(vec![*start, *goal]);
        }
        let d = space.dim();
        let gamma = gamma_rrt_star(space.measure(), d);
        let mut pts = vec![*start];
        let mut parent = vec![usize::MAX];
        let mut cost = vec![0.0f32];
        let mut children: Vec<Vec<usize>> = vec![vec![]];
        // Tree nodes that connect straight to the goal.
        let mut goal_links: Vec<usize> = vec![];
        let mut first_solution: Option<usize> = None;
        for it in 0..self.max_iterations {
            if first_solution.is_some_and(|f| it >= f + self.refine_iterations) {
                break;
            }
            let x_rand = if rng.f64() < self.goal_bias { *goal } else { space.sample_uniform(rng) };
            let i_near = nearest(&pts, &x_rand);
            let x_new = steer(&pts[i_near], &x_rand, self.range);
            if !space.motion_valid(&pts[i_near], &x_new) {
                continue;
            }
            let n = pts.len() as f32 + 1.0;
            let r = (gamma * (n.ln() / n).powf(1.0 / d as f32)).min(self.range);
            let mut near = within(&pts, &x_new, r);
            if !near.contains(&i_near) {
                near.push(i_near);
            }
            // Best parent: cheapest cost-to-come first, the first collision-free one wins.
            let mut by_cost: Vec<(f32, usize)> = near.iter().map(|&j| (cost[j] + (pts[j] - x_new).norm(), j)).collect();
            by_cost.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let mut chosen = None;
            for &(c, j) in &by_cost {
                if j == i_near || space.motion_valid(&pts[j], &x_new) {
                    chosen = Some((c, j));
                    break;
                }
            }
            let Some((c_new, p_new)) = chosen else { continue };
            let k = pts.len();
            pts.push(x_new);
            parent.push(p_new);
            cost.push(c_new);
            children.push(vec![]);
            children[p_new].push(k);
            // Rewire neighbours through the new node when cheaper.
            for &j in &near {
                if j == p_new {
                    continue;
                }
                let c_via = c_new + (pts[j] - x_new).norm();
                if c_via + 1e-6 < cost[j] && space.motion_valid(&x_new, &pts[j]) {
                    let old = parent[j];
                    children[old].retain(|&c| c != j);
                    parent[j] = k;
                    children[k].push(j);
                    let delta = c_via - cost[j];
                    propagate(&mut cost, &children, j, delta);
                }
            }
            if (x_new - goal).norm() <= self.range && space.motion_valid(&x_new, goal) {
                goal_links.push(k);
                first_solution.get_or_insert(it);
            }
        }
        let best = goal_links.iter().copied().min_by(|&a, &b| (cost[a] + (pts[a] - goal).norm()).total_cmp(&(cost[b] + (pts[b] - goal).norm())))?;
        let mut path = trace_back(&pts, &parent, best);
        path.push(*goal);
        Some(path)
    }
}

/// Add `delta` to the cost of `node` and all its descendants.
fn propagate(cost: &mut [f32], children: &[Vec<usize>], node: usize, delta: f32) {
    let mut stack = vec![node];
    while let Some(n) = stack.pop() {
        cost[n] += delta;
        stack.extend(children[n].iter().copied());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_scenes::check_planner;

    #[test]
    fn finds_collision_free_paths_deterministically() {
        check_planner(&mut || Box::new(RrtStar::default()));
    }
}
