//! BIT* — Batch Informed Trees (Gammell, Srinivasa & Barfoot 2015), following the paper's
//! Algorithms 1–3: batches of samples drawn from the informed set of the current solution, an
//! implicit random geometric graph over samples ∪ tree, and a vertex queue and an edge queue both
//! ordered by the estimated solution cost through them (g_T(v) + ĉ(v,x) + ĥ(x)), with lazy
//! collision checks, rewiring and pruning of everything that cannot improve the solution.
//!
//! Simplifications (documented so no one mistakes this for OMPL's tuned BITstar): the queues are
//! plain vectors searched linearly for their best element (exact under the cost-to-come updates
//! that rewiring causes, at O(|Q|) per pop, fine for the few thousand edges of a 6 m leg), and the
//! run is bounded by batch counts instead of a time limit.
use super::space::{informed_measure, unit_ball_measure, Space};
use super::{trace_back, GeometricPlanner};
use fafp_types::rng::Rng;
use fafp_types::Vec3;
use std::collections::HashSet;

pub struct BitStar {
    pub samples_per_batch: usize,
    pub max_batches: usize,
    /// Batches run after the first solution is found (refinement).
    pub refine_batches: usize,
    /// Radius tuning η of r_BIT* (> 1).
    pub eta: f32,
    /// Cap on processed edges, a guard against pathological scenes.
    pub max_edges: usize,
}

impl Default for BitStar {
    fn default() -> Self {
        BitStar { samples_per_batch: 60, max_batches: 12, refine_batches: 2, eta: 1.1, max_edges: 20_000 }
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Sample,
    Vertex,
    Dead,
}

const START: usize = 0;
const GOAL: usize = 1;
const NONE: usize = usize::MAX;

struct Search<'s, 'f> {
    space: &'s Space<'f>,
    pts: Vec<Vec3>,
    kind: Vec<Kind>,
    g: Vec<f32>,
    parent: Vec<usize>,
    children: Vec<Vec<usize>>,
    /// Vertex existed when the current batch began (its vertex–vertex edges were already queued).
    old: Vec<bool>,
    qv: Vec<usize>,
    qe: Vec<(usize, usize)>,
    bad_edges: HashSet<(usize, usize)>,
    radius: f32,
}

impl Search<'_, '_> {
    fn g_hat(&self, i: usize) -> f32 {
        (self.pts[i] - self.pts[START]).norm()
    }
    fn h_hat(&self, i: usize) -> f32 {
        (self.pts[i] - self.pts[GOAL]).norm()
    }
    fn c_hat(&self, a: usize, b: usize) -> f32 {
        (self.pts[a] - self.pts[b]).norm()
    }
    fn best_cost(&self) -> f32 {
        self.g[GOAL]
    }

    fn add_point(&mut self, p: Vec3, kind: Kind) -> usize {
        self.pts.push(p);
        self.kind.push(kind);
        self.g.push(f32::INFINITY);
        self.parent.push(NONE);
        self.children.push(vec![]);
        self.old.push(false);
        self.pts.len() - 1
    }

    /// Best vertex-queue entry by g_T(v) + ĥ(v): (position in qv, value).
    fn best_vertex(&self) -> Option<(usize, f32)> {
        self.qv.iter().enumerate().map(|(k, &v)| (k, self.g[v] + self.h_hat(v))).min_by(|a, b| a.1.total_cmp(&b.1).then(self.qv[a.0].cmp(&self.qv[b.0])))
    }

    /// Best edge-queue entry by g_T(v) + ĉ(v,x) + ĥ(x), ties by g_T(v) + ĉ(v,x).
    fn best_edge(&self) -> Option<(usize, f32)> {
        let key = |&(v, x): &(usize, usize)| (self.g[v] + self.c_hat(v, x) + self.h_hat(x), self.g[v] + self.c_hat(v, x), v, x);
        self.qe
            .iter()
            .enumerate()
            .map(|(k, e)| (k, key(e)))
            .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0).then(a.1 .1.total_cmp(&b.1 .1)).then((a.1 .2, a.1 .3).cmp(&(b.1 .2, b.1 .3))))
            .map(|(k, key)| (k, key.0))
    }

    /// Algorithm 2 (ExpandVertex).
    fn expand(&mut self, v: usize) {
        let c = self.best_cost();
        let r2 = self.radius * self.radius;
        let gv_hat = self.g_hat(v);
        for x in 0..self.pts.len() {
            if x == v || (self.pts[x] - self.pts[v]).norm_squared() > r2 {
                continue;
            }
            match self.kind[x] {
                Kind::Sample => {
                    if gv_hat + self.c_hat(v, x) + self.h_hat(x) < c {
                        self.qe.push((v, x));
                    }
                }
                Kind::Vertex if !self.old[v] => {
                    let in_tree = self.parent[x] == v || self.parent[v] == x;
                    if !in_tree && gv_hat + self.c_hat(v, x) + self.h_hat(x) < c && self.g[v] + self.c_hat(v, x) < self.g[x] {
                        self.qe.push((v, x));
                    }
                }
                _ => {}
            }
        }
    }

    /// Algorithm 3 (Prune): drop what cannot beat `c`; tree vertices cut off become samples again.
    fn prune(&mut self, c: f32) {
        if !c.is_finite() {
            return;
        }
        for i in 0..self.pts.len() {
            if i == START || i == GOAL {
                continue;
            }
            let f = self.g_hat(i) + self.h_hat(i);
            match self.kind[i] {
                Kind::Sample if f >= c => self.kind[i] = Kind::Dead,
                Kind::Vertex if f > c => self.kind[i] = Kind::Dead,
                _ => {}
            }
        }
        // Re-derive the tree from the root through live vertices.
        let mut reached = vec![false; self.pts.len()];
        let mut stack = vec![START];
        reached[START] = true;
        while let Some(n) = stack.pop() {
            let kids = std::mem::take(&mut self.children[n]);
            let live: Vec<usize> = kids.into_iter().filter(|&k| self.kind[k] == Kind::Vertex).collect();
            for &k in &live {
                reached[k] = true;
                stack.push(k);
            }
            self.children[n] = live;
        }
        for i in 0..self.pts.len() {
            if self.kind[i] == Kind::Vertex && !reached[i] {
                self.kind[i] = if self.g_hat(i) + self.h_hat(i) < c || i == GOAL { Kind::Sample } else { Kind::Dead };
                self.g[i] = f32::INFINITY;
                self.parent[i] = NONE;
                self.children[i].clear();
            }
        }
    }

    /// r_BIT* for q = |V| + |X_samples| states.
    fn update_radius(&mut self, eta: f32) {
        let q = self.kind.iter().filter(|k| **k != Kind::Dead).count().max(2) as f32;
        let d = self.space.dim();
        let df = d as f32;
        let c_min = self.c_hat(START, GOAL);
        let mu = self.space.measure().min(informed_measure(self.best_cost(), c_min, d));
        self.radius = 2.0 * eta * (1.0 + 1.0 / df).powf(1.0 / df) * (mu / unit_ball_measure(d)).powf(1.0 / df) * (q.ln() / q).powf(1.0 / df);
    }

    /// Set `x`'s parent to `v` at cost-to-come `gx`, updating the costs of x's subtree.
    fn connect(&mut self, v: usize, x: usize, gx: f32) {
        if self.kind[x] == Kind::Vertex {
            let p = self.parent[x];
            if p != NONE {
                self.children[p].retain(|&k| k != x);
            }
            let delta = gx - self.g[x];
            let mut stack = self.children[x].clone();
            while let Some(n) = stack.pop() {
                self.g[n] += delta;
                stack.extend(self.children[n].iter().copied());
            }
        } else {
            self.kind[x] = Kind::Vertex;
            self.old[x] = false;
            self.qv.push(x);
        }
        self.g[x] = gx;
        self.parent[x] = v;
        self.children[v].push(x);
    }
}

impl GeometricPlanner for BitStar {
    fn solve(&mut self, space: &Space, start: &Vec3, goal: &Vec3, rng: &mut Rng) -> Option<Vec<Vec3>> {
        if !space.is_valid(start) || !space.is_valid(goal) {
            return None;
        }
        if space.motion_valid(start, goal) {
            return Some(vec![*start, *goal]);
        }
        let mut s = Search {
            space,
            pts: vec![],
            kind: vec![],
            g: vec![],
            parent: vec![],
            children: vec![],
            old: vec![],
            qv: vec![],
            qe: vec![],
            bad_edges: HashSet::new(),
            radius: f32::INFINITY,
        };
        s.add_point(*start, Kind::Vertex);
        s.add_point(*goal, Kind::Sample);
        s.g[START] = 0.0;
        let (mut batches, mut solved_at, mut edges) = (0usize, None::<usize>, 0usize);
        loop {
            if s.qe.is_empty() && s.qv.is_empty() {
                let done = batches >= self.max_batches || solved_at.is_some_and(|b| batches >= b + self.refine_batches);
                if done || edges >= self.max_edges {
                    break;
                }
                let c = s.best_cost();
                s.prune(c);
                let mut added = 0;
                for _ in 0..self.samples_per_batch * 20 {
                    if added == self.samples_per_batch {
                        break;
                    }
                    let p = space.sample_informed(start, goal, c, rng);
                    if space.is_valid(&p) {
                        s.add_point(p, Kind::Sample);
                        added += 1;
                    }
                }
                for i in 0..s.pts.len() {
                    s.old[i] = s.kind[i] == Kind::Vertex;
                }
                s.qv = (0..s.pts.len()).filter(|&i| s.kind[i] == Kind::Vertex).collect();
                s.update_radius(self.eta);
                batches += 1;
            }
            // Expand vertices while one could still lead to a better edge than the best queued one.
            while let Some((k, vv)) = s.best_vertex() {
                let ev = s.best_edge().map(|e| e.1).unwrap_or(f32::INFINITY);
                if vv > ev {
                    break;
                }
                let v = s.qv.swap_remove(k);
                s.expand(v);
            }
            let Some((k, ev)) = s.best_edge() else {
                s.qv.clear();
                continue;
            };
            let (v, x) = s.qe.swap_remove(k);
            edges += 1;
            let c_best = s.best_cost();
            if ev >= c_best {
                // Nothing left in this batch can improve the solution.
                s.qe.clear();
                s.qv.clear();
                continue;
            }
            let key = (v.min(x), v.max(x));
            if s.bad_edges.contains(&key) {
                continue;
            }
            let c_hat = s.c_hat(v, x);
            if s.g_hat(v) + c_hat + s.h_hat(x) >= c_best || s.g[v] + c_hat >= s.g[x] {
                continue;
            }
            if !space.motion_valid(&s.pts[v], &s.pts[x]) {
                s.bad_edges.insert(key);
                continue;
            }
            let gx = s.g[v] + c_hat;
            s.connect(v, x, gx);
            if x == GOAL {
                solved_at.get_or_insert(batches);
            }
            // Drop queued edges into x that can no longer improve it.
            let (g, pts) = (&s.g, &s.pts);
            s.qe.retain(|&(w, y)| y != x || g[w] + (pts[w] - pts[x]).norm() < g[x]);
        }
        if !s.best_cost().is_finite() {
            return None;
        }
        Some(trace_back(&s.pts, &s.parent, GOAL))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_scenes::check_planner;

    #[test]
    fn finds_collision_free_paths_deterministically() {
        check_planner(&mut || Box::new(BitStar::default()));
    }
}
