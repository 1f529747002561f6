//! `future-mpc`: the paper's hand-designed receding-horizon reference.
//!
//! Reference g_i: the target's path delayed by d*/v (follow distance d* = 2 m over the target's speed),
//! taken from the history and the most confident predicted future.
//!
//! Decision variables: accelerations at one knot per executed prefix (every K_exec steps), linearly
//! interpolated in between, integrated as a double integrator from the current UAV state with speed
//! and acceleration limits. Objective over the horizon, against the *predicted* target future (the
//! most confident hypothesis) and cylinders fitted to the local points:
//!
//! J = Σ_i e^{−i/24}·[‖p_i − g_i‖_xy − 0.3]_+² + w_z (z_i − z*)²
//!   + Σ_i ω_i Σ_c ( w_clr [d_safe − d_c(p_i)]_+² + w_hit·1{d_c(p_i) < r_uav + 0.05} )
//!   + w_a Σ‖a_i‖² + w_j Σ‖(a_i − a_{i−1})/Δt‖²,   ω_i = 1 + 4 e^{−i/8} (executed steps matter most)
//!
//! The tracking and clearance terms are `flow::selection`'s, which scores a flow planner's candidates
//! by the same objective. Minimised by the cross-entropy method (deterministic seed per replan), warm-started from the
//! previous solution shifted by one knot.
use crate::flow::selection::{add_risk, tracking_term, HIT_MARGIN};
use crate::safety::cylinder_fit::{fit_cylinders, Cylinder};
use fafp_types::error::Result;
use fafp_types::rng::Rng;
use fafp_types::planner::{Planner, PlannerInput};
use fafp_types::Vec3;

pub struct FutureMpc {
    pub samples: usize,
    pub iterations: usize,
    pub elites: usize,
    pub standoff: f32,
    pub d_safe: f32,
    pub uav_radius: f32,
    /// Previous mean knots, world frame (rotated into each new ego frame).
    warm: Option<Vec<Vec3>>,
}

impl Default for FutureMpc {
    fn default() -> Self {
        FutureMpc { samples: 96, iterations: 6, elites: 12, standoff: super::FOLLOW_DISTANCE, d_safe: 0.9, uav_radius: 0.25, warm: None }
    }
}

struct Problem<'a> {
    v0: Vec3,
    a0: Vec3,
    reference: &'a [Vec3],
    cylinders: &'a [Cylinder],
    dt: f32,
    horizon: usize,
    knot_every: usize,
    max_speed: f32,
    max_accel: f32,
    z_star: f32,
    z_lo: f32,
    z_hi: f32,
    d_safe: f32,
    r_hit: f32,
}

impl Problem<'_> {
    fn accel_at(&self, knots: &[Vec3], i: usize) -> Vec3 {
        let k = i / self.knot_every;
        let u = (i % self.knot_every) as f32 / self.knot_every as f32;
        let a = knots[k.min(knots.len() - 1)];
        let b = knots[(k + 1).min(knots.len() - 1)];
        let mut acc = a * (1.0 - u) + b * u;
        let n = acc.norm();
        if n > self.max_accel {
            acc *= self.max_accel / n;
        }
        acc
    }

    /// Integrate the knots into waypoints p_1..p_H.
    fn rollout(&self, knots: &[Vec3]) -> Vec<Vec3> {
        let mut p = Vec3::zeros();
        let mut v = self.v0;
        (0..self.horizon)
            .map(|i| {
                v += self.accel_at(knots, i) * self.dt;
                let s = v.xy().norm();
                if s > self.max_speed {
                    let f = self.max_speed / s;
                    v.x *= f;
                    v.y *= f;
                }
                v.z = v.z.clamp(-1.5, 1.5);
                p += v * self.dt;
                p.z = p.z.clamp(self.z_lo, self.z_hi);
                p
            })
            .collect()
    }

    fn cost(&self, knots: &[Vec3]) -> f32 {
        let traj = self.rollout(knots);
        let mut j = 0.0f32;
        let mut a_prev = self.a0;
        for (i, p) in traj.iter().enumerate() {
            let y = self.reference[i.min(self.reference.len() - 1)];
            // Near-term tracking matters most: the predicted future grows less certain with time.
            j += tracking_term(i, p, &y) + 2.0 * (p.z - self.z_star).powi(2);
            for c in self.cylinders {
                add_risk(&mut j, i, c.distance(p), self.d_safe, self.r_hit);
            }
            let a = self.accel_at(knots, i);
            j += 0.02 * a.norm_squared() + 0.01 * ((a - a_prev) / self.dt).norm_squared() * self.dt;
            a_prev = a;
        }
        j
    }
}

impl Planner for FutureMpc {
    fn name(&self) -> &str {
        "future-mpc"
    }

    fn set_clearance_margin(&mut self, margin: f32) {
        self.d_safe = Self::default().d_safe + margin.max(0.0);
    }

    fn reset(&mut self) {
        self.warm = None;
    }

    fn plan(&mut self, input: &PlannerInput) -> Result<Vec<Vec3>> {
        let h = input.horizon;
        let knot_every = input.k_exec.max(1);
        let n_knots = h.div_ceil(knot_every) + 1;
        let reference = crate::follow_prior::lagged_reference(input, self.standoff);
        let cylinders = fit_cylinders(input.obstacles, -input.frame.origin.z);
        let prob = Problem {
            v0: input.uav.velocity,
            a0: input.uav.acceleration,
            reference: &reference,
            cylinders: &cylinders,
            dt: input.dt,
            horizon: h,
            knot_every,
            max_speed: input.limits.max_speed,
            max_accel: input.limits.max_accel,
            z_star: input.limits.altitude,
            z_lo: input.limits.z_min,
            z_hi: input.limits.z_max,
            d_safe: self.d_safe,
            r_hit: self.uav_radius + HIT_MARGIN,
        };
        // Warm start: previous solution shifted by one knot, rotated into this ego frame.
        let mut mu: Vec<Vec3> = match &self.warm {
            Some(w) => {
                let mut m: Vec<Vec3> = w.iter().skip(1).map(|a| input.frame.vec_to_ego(a)).collect();
                m.resize(n_knots, *m.last().unwrap_or(&Vec3::zeros()));
                m
            }
            None => vec![Vec3::zeros(); n_knots],
        };
        let mut sigma: Vec<Vec3> = vec![Vec3::new(1.5, 1.5, 0.5); n_knots];
        let mut rng = Rng::derive(input.noise_seed, &[0x4d50_43, input.replan_index as u64]);
        let mut best = (prob.cost(&mu), mu.clone());
        for _ in 0..self.iterations {
            let mut pop: Vec<(f32, Vec<Vec3>)> = Vec::with_capacity(self.samples + 2);
            pop.push((best.0, best.1.clone()));
            // A braking candidate keeps a safe option in every population.
            let brake: Vec<Vec3> = vec![-input.uav.velocity / (input.dt * knot_every as f32); n_knots];
            pop.push((prob.cost(&brake), brake));
            let coast = vec![Vec3::zeros(); n_knots];
            pop.push((prob.cost(&coast), coast));
            for _ in 0..self.samples {
                let k: Vec<Vec3> = mu
                    .iter()
                    .zip(&sigma)
                    .map(|(m, s)| Vec3::new(m.x + s.x * rng.normal() as f32, m.y + s.y * rng.normal() as f32, m.z + s.z * rng.normal() as f32))
                    .collect();
                pop.push((prob.cost(&k), k));
            }
            pop.sort_by(|a, b| a.0.total_cmp(&b.0));
            if pop[0].0 < best.0 {
                best = pop[0].clone();
            }
            let e = &pop[..self.elites.min(pop.len())];
            for k in 0..n_knots {
                let m: Vec3 = e.iter().map(|(_, x)| x[k]).sum::<Vec3>() / e.len() as f32;
                let var: Vec3 = e.iter().map(|(_, x)| (x[k] - m).component_mul(&(x[k] - m))).sum::<Vec3>() / e.len() as f32;
                mu[k] = m;
                sigma[k] = var.map(|v| v.sqrt().max(0.05));
            }
        }
        self.warm = Some(best.1.iter().map(|a| input.frame.vec_to_world(a)).collect());
        Ok(prob.rollout(&best.1))
    }
}
