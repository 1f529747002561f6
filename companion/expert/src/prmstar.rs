//! PRM* (Karaman & Frazzoli 2011), k-nearest form as in OMPL's PRMstar: valid samples joined to
//! their k = e(1 + 1/d) ln n nearest neighbours by collision-free straight edges, queries answered
//! by A*. The roadmap is grown (doubled) until every query is answered or the budget is spent; all
//! legs of one expert query share one roadmap, which is what makes PRM a multi-query planner.
use super::space::Space;
use super::GeometricPlanner;
use fafp_types::rng::Rng;
use fafp_types::Vec3;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashSet};

pub struct PrmStar {
    /// Initial roadmap size per unit area (per m³ in 3-D).
    pub density: f32,
    pub min_nodes: usize,
    pub max_nodes: usize,
}

impl Default for PrmStar {
    fn default() -> Self {
        PrmStar { density: 0.5, min_nodes: 150, max_nodes: 2400 }
    }
}

struct Roadmap {
    pts: Vec<Vec3>,
    adj: Vec<Vec<(usize, f32)>>,
    checked: HashSet<(usize, usize)>,
}

impl Roadmap {
    /// Connect nodes `from..` to their k nearest neighbours among all nodes.
    fn connect_new(&mut self, space: &Space, from: usize) {
        let n = self.pts.len();
        let d = space.dim() as f32;
        let k = ((std::f32::consts::E * (1.0 + 1.0 / d) * (n as f32).ln()).ceil() as usize).max(1);
        for i in from..n {
            let p = self.pts[i];
            let mut by_dist: Vec<(f32, usize)> = (0..n).filter(|&j| j != i).map(|j| ((self.pts[j] - p).norm_squared(), j)).collect();
            let kk = k.min(by_dist.len());
            if kk == 0 {
                continue;
            }
            by_dist.select_nth_unstable_by(kk - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            by_dist.truncate(kk);
            by_dist.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for (_, j) in by_dist {
                let key = (i.min(j), i.max(j));
                if !self.checked.insert(key) {
                    continue;
                }
                if space.motion_valid(&p, &self.pts[j]) {
                    let w = (self.pts[j] - p).norm();
                    self.adj[i].push((j, w));
                    self.adj[j].push((i, w));
                }
            }
        }
    }

    fn add_samples(&mut self, space: &Space, count: usize, rng: &mut Rng) {
        let mut added = 0;
        for _ in 0..count * 20 {
            if added == count {
                break;
            }
            let q = space.sample_uniform(rng);
            if space.is_valid(&q) {
                self.pts.push(q);
                self.adj.push(vec![]);
                added += 1;
            }
        }
    }

    /// A* from node `s` to node `g` (Euclidean heuristic).
    fn astar(&self, s: usize, g: usize) -> Option<Vec<Vec3>> {
        let n = self.pts.len();
        let h = |i: usize| (self.pts[i] - self.pts[g]).norm();
        let mut cost = vec![f32::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        cost[s] = 0.0;
        heap.push(Entry(h(s), s));
        while let Some(Entry(f, i)) = heap.pop() {
            if i == g {
                let mut path = vec![self.pts[g]];
                let mut c = g;
                while prev[c] != usize::MAX {
                    c = prev[c];
                    path.push(self.pts[c]);
                }
                path.reverse();
                return Some(path);
            }
            if f > cost[i] + h(i) + 1e-6 {
                continue; // stale entry
            }
            for &(j, w) in &self.adj[i] {
                let c = cost[i] + w;
                if c < cost[j] {
                    cost[j] = c;
                    prev[j] = i;
                    heap.push(Entry(c + h(j), j));
                }
            }
        }
        None
    }
}

/// Min-heap entry (f, node), ties broken by node index for determinism.
#[derive(PartialEq)]
struct Entry(f32, usize);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

impl PrmStar {
    /// One roadmap in `space` answering the legs points[0] → points[1] → …; a leg whose straight
    /// line is free is answered by it, as the single-query planners do.
    pub fn solve_chain(&self, space: &Space, points: &[Vec3], rng: &mut Rng) -> Option<Vec<Vec<Vec3>>> {
        if points.len() < 2 || !points.iter().all(|p| space.is_valid(p)) {
            return None;
        }
        let direct: Vec<bool> = points.windows(2).map(|w| space.motion_valid(&w[0], &w[1])).collect();
        if direct.iter().all(|d| *d) {
            return Some(points.windows(2).map(|w| w.to_vec()).collect());
        }
        let mut rm = Roadmap { pts: points.to_vec(), adj: vec![vec![]; points.len()], checked: HashSet::new() };
        let q = points.len();
        let mut target = ((space.measure() * self.density) as usize).clamp(self.min_nodes, self.max_nodes);
        let mut connected = 0usize;
        loop {
            let have = rm.pts.len() - q;
            rm.add_samples(space, target.saturating_sub(have), rng);
            rm.connect_new(space, connected);
            connected = rm.pts.len();
            let legs: Option<Vec<Vec<Vec3>>> = (0..q - 1).map(|i| if direct[i] { Some(points[i..=i + 1].to_vec()) } else { rm.astar(i, i + 1) }).collect();
            if legs.is_some() || target >= self.max_nodes {
                return legs;
            }
            target = (target * 2).min(self.max_nodes);
        }
    }
}

impl GeometricPlanner for PrmStar {
    fn solve(&mut self, space: &Space, start: &Vec3, goal: &Vec3, rng: &mut Rng) -> Option<Vec<Vec3>> {
        self.solve_chain(space, &[*start, *goal], rng).and_then(|mut l| l.pop())
    }

    fn solve_legs(&mut self, spaces: &[Space], points: &[Vec3], rng: &mut Rng) -> Option<Vec<Vec<Vec3>>> {
        let first = spaces.first()?;
        let (mut lo, mut hi) = (first.lo, first.hi);
        for s in spaces {
            lo = lo.inf(&s.lo);
            hi = hi.sup(&s.hi);
        }
        let union = Space::new(first.field, first.clearance, lo, hi);
        self.solve_chain(&union, points, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_scenes::check_planner;

    #[test]
    fn finds_collision_free_paths_deterministically() {
        check_planner(&mut || Box::new(PrmStar::default()));
    }
}
