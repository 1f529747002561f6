//! Analytic target predictor: constant velocity plus constant-turn-rate variants, scored by how
//! well each would have predicted the recent history. The learned Mamba predictor plugs into the
//! same [`Predictor`] trait.
use fafp_types::error::{CoreError, Result};
use fafp_types::predictor::{Predictor, PredictorInput, TargetFutures};
use fafp_types::Vec3;

/// K hypotheses: CV, CTRV at the estimated turn rate, and CTRV at that rate ± `turn_spread`.
pub struct ConstantVelocityPredictor {
    pub turn_spread: f32,
}

impl Default for ConstantVelocityPredictor {
    fn default() -> Self {
        ConstantVelocityPredictor { turn_spread: 0.25 }
    }
}

/// Least-squares velocity over the last `n` samples (spacing dt).
pub fn velocity_fit(h: &[Vec3], n: usize, dt: f32) -> Vec3 {
    let n = n.min(h.len());
    if n < 2 {
        return Vec3::zeros();
    }
    let s = &h[h.len() - n..];
    let tm = (n as f32 - 1.0) / 2.0;
    let pm: Vec3 = s.iter().sum::<Vec3>() / n as f32;
    let (mut num, mut den) = (Vec3::zeros(), 0.0);
    for (i, p) in s.iter().enumerate() {
        let dtt = i as f32 - tm;
        num += (p - pm) * dtt;
        den += dtt * dtt;
    }
    num / (den * dt)
}

fn heading(v: &Vec3) -> f32 {
    v.y.atan2(v.x)
}

fn wrap(a: f32) -> f32 {
    let mut a = a % std::f32::consts::TAU;
    if a > std::f32::consts::PI {
        a -= std::f32::consts::TAU;
    } else if a < -std::f32::consts::PI {
        a += std::f32::consts::TAU;
    }
    a
}

/// Turn rates decay with this time constant (s): targets turn, then straighten out, rather than
/// circling for the whole 12.8 s horizon.
const TURN_DECAY_S: f32 = 2.0;

/// Roll out constant speed + a decaying turn rate `omega` from `p` with velocity `v`.
fn ctrv(p: Vec3, v: Vec3, omega: f32, dt: f32, steps: usize) -> Vec<Vec3> {
    let speed = v.x.hypot(v.y);
    let mut th = heading(&v);
    let mut q = p;
    let decay = (-dt / TURN_DECAY_S).exp();
    let mut w = omega;
    (0..steps)
        .map(|_| {
            th += w * dt;
            w *= decay;
            q += Vec3::new(speed * th.cos(), speed * th.sin(), v.z) * dt;
            q
        })
        .collect()
}

impl Predictor for ConstantVelocityPredictor {
    fn name(&self) -> &str {
        "constant-velocity"
    }

    fn predict(&self, input: &PredictorInput) -> Result<TargetFutures> {
        let h = input.target_history;
        if h.is_empty() || h.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(CoreError::InvalidInput("target history empty or non-finite".into()));
        }
        let dt = input.dt;
        let cur = *h.last().unwrap_or(&Vec3::zeros());
        let v = velocity_fit(h, 4, dt);
        // Turn rate from the heading change between the older and newer halves of the history.
        let half = h.len() / 2;
        let omega = if half >= 3 {
            let v_old = velocity_fit(&h[..half], half, dt);
            let v_new = velocity_fit(&h[half..], h.len() - half, dt);
            if v_old.xy().norm() > 0.3 && v_new.xy().norm() > 0.3 {
                wrap(heading(&v_new) - heading(&v_old)) / (half as f32 * dt)
            } else {
                0.0
            }
        } else {
            0.0
        };
        let omegas = [0.0, omega, omega + self.turn_spread, omega - self.turn_spread];
        let k = input.k.max(1);
        // Back-test: predict the last `n` history samples from the sample n steps earlier.
        let n = (h.len() / 3).max(1).min(h.len() - 1);
        let hypotheses: Vec<Vec<Vec3>> = (0..k).map(|i| ctrv(cur, v, omegas[i % 4] * (1 + i / 4) as f32, dt, input.horizon)).collect();
        let logits = (0..k)
            .map(|i| {
                if h.len() < 3 || n == 0 {
                    return -(i as f32);
                }
                let base = h.len() - 1 - n;
                let vb = velocity_fit(&h[..=base], 4, dt);
                let pred = ctrv(h[base], vb, omegas[i % 4] * (1 + i / 4) as f32, dt, n);
                let err: f32 = pred.iter().zip(&h[base + 1..]).map(|(a, b)| (a - b).norm()).sum::<f32>() / n as f32;
                -err / 0.25 - 0.01 * i as f32
            })
            .collect();
        Ok(TargetFutures { hypotheses, logits })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fafp_types::vehicle::UavState;

    fn input(h: &[Vec3]) -> PredictorInput<'_> {
        PredictorInput { target_history: h, obstacles: &[], uav: UavState::default(), dt: 0.2, horizon: 64, k: 4 }
    }

    #[test]
    fn straight_line_is_extrapolated_exactly() {
        let h: Vec<Vec3> = (0..16).map(|i| Vec3::new(i as f32 * 0.4, 1.0, 2.0)).collect();
        let f = ConstantVelocityPredictor::default().predict(&input(&h)).unwrap();
        assert_eq!((f.hypotheses.len(), f.hypotheses[0].len()), (4, 64));
        let best = &f.hypotheses[f.best()];
        assert!((best[63] - Vec3::new(15.0 * 0.4 + 64.0 * 0.4, 1.0, 2.0)).norm() < 1e-2);
    }

    #[test]
    fn turning_target_prefers_the_turn_hypothesis() {
        // Circle of radius 5 at 2 m/s: omega = 0.4 rad/s.
        let h: Vec<Vec3> = (0..16).map(|i| {
            let a = 0.4 * 0.2 * i as f32;
            Vec3::new(5.0 * a.sin(), 5.0 - 5.0 * a.cos(), 0.0)
        }).collect();
        let f = ConstantVelocityPredictor::default().predict(&input(&h)).unwrap();
        assert_ne!(f.best(), 0, "CV should not win on a circle: {:?}", f.logits);
    }

    #[test]
    fn non_finite_history_is_rejected() {
        let h = vec![Vec3::new(f32::NAN, 0.0, 0.0); 16];
        assert!(ConstantVelocityPredictor::default().predict(&input(&h)).is_err());
    }
}
