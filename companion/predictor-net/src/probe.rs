//! The paper's target-predictor quality probe (Appendix "Target Predictor Quality Probe").
//!
//! Complexity score of a record = mean absolute heading-change rate of its ground-truth future
//! (rad/s): headings of consecutive horizontal displacements longer than 2 cm, summed absolute
//! wrapped differences, divided by the horizon duration H·Δt. Held-out (test-split) records are split
//! at the median score into Simple (≤ median) and Complex (> median); up to 160 records are drawn
//! from each bin with seed 0. Metrics are between predicted and true target futures (not the UAV).
use crate::data::Sample;
use fafp_types::predictor::{Predictor, PredictorInput};
use fafp_types::vehicle::UavState;
use fafp_types::Vec3;

pub const PER_BIN: usize = 160;

fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let mut a = a % t;
    if a > std::f32::consts::PI {
        a -= t;
    } else if a < -std::f32::consts::PI {
        a += t;
    }
    a
}

/// Mean absolute heading-change rate of `future` (rad/s).
pub fn complexity(future: &[Vec3], dt: f32) -> f32 {
    let heads: Vec<f32> = future.windows(2).filter_map(|w| {
        let d = w[1] - w[0];
        (d.xy().norm() > 0.02).then(|| d.y.atan2(d.x))
    }).collect();
    let turn: f32 = heads.windows(2).map(|w| wrap(w[1] - w[0]).abs()).sum();
    turn / (future.len().max(1) as f32 * dt)
}

/// (Simple, Complex) bins of up to `per_bin` samples each.
pub fn bins<'a>(samples: &'a [Sample], per_bin: usize, seed: u64) -> (Vec<&'a Sample>, Vec<&'a Sample>) {
    let mut scored: Vec<(f32, &'a Sample)> = samples.iter().map(|s| (complexity(&s.future, s.dt), s)).collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.scene_id.cmp(&b.1.scene_id)).then(a.1.replan.cmp(&b.1.replan)));
    let mid = scored.len().div_ceil(2);
    let mut rng = fafp_types::rng::Rng::new(seed);
    let mut pick = |v: &[(f32, &'a Sample)]| -> Vec<&'a Sample> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        for i in (1..idx.len()).rev() {
            idx.swap(i, rng.below(i + 1));
        }
        let mut out: Vec<&'a Sample> = idx.into_iter().take(per_bin).map(|i| v[i].1).collect();
        out.sort_by(|a, b| a.scene_id.cmp(&b.scene_id).then(a.replan.cmp(&b.replan)));
        out
    };
    let simple = pick(&scored[..mid]);
    let complex = pick(&scored[mid..]);
    (simple, complex)
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ProbeRow {
    pub method: String,
    pub bin: String,
    pub records: usize,
    pub complexity: f64,
    pub ade: f64,
    pub fde: f64,
    pub finite_rate: f64,
    /// Share of records whose most confident hypothesis is also the best (lowest ADE) of the K:
    /// the confidence calibration (1/K for a blind choice).
    pub top1_best: f64,
}

/// Evaluate a predictor on records: (top-1-by-confidence row, min-over-K row).
pub fn evaluate(pred: &dyn Predictor, label: &str, bin: &str, records: &[&Sample], k: usize) -> (ProbeRow, ProbeRow) {
    let mut top = ProbeRow { method: format!("{label} (top-1 by confidence)"), bin: bin.into(), records: records.len(), ..Default::default() };
    let mut mk = ProbeRow { method: format!("{label} (min over K={k})"), bin: bin.into(), records: records.len(), ..Default::default() };
    let mut finite = 0usize;
    for s in records {
        top.complexity += complexity(&s.future, s.dt) as f64;
        let input = PredictorInput { target_history: &s.history, obstacles: &s.obstacles, uav: UavState { position: Vec3::zeros(), velocity: s.uav_vel, acceleration: s.uav_acc }, dt: s.dt, horizon: s.future.len(), k };
        let Ok(f) = pred.predict(&input) else { continue };
        if !f.is_finite() || f.hypotheses.is_empty() || f.hypotheses.iter().any(|h| h.len() != s.future.len()) {
            continue;
        }
        finite += 1;
        let err = |h: &[Vec3]| -> (f64, f64) {
            let d: Vec<f32> = h.iter().zip(&s.future).map(|(a, b)| (a - b).norm()).collect();
            (d.iter().sum::<f32>() as f64 / d.len() as f64, *d.last().unwrap_or(&0.0) as f64)
        };
        let (a, fd) = err(&f.hypotheses[f.best()]);
        top.ade += a;
        top.fde += fd;
        let errs: Vec<(f64, f64)> = f.hypotheses.iter().map(|h| err(h)).collect();
        let min_ade = errs.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
        top.top1_best += f64::from(u8::from(a <= min_ade));
        mk.ade += min_ade;
        mk.fde += errs.iter().map(|e| e.1).fold(f64::INFINITY, f64::min);
    }
    let n = records.len().max(1) as f64;
    top.complexity /= n;
    top.finite_rate = finite as f64 / n;
    for r in [&mut top, &mut mk] {
        r.ade /= finite.max(1) as f64;
        r.fde /= finite.max(1) as f64;
    }
    top.top1_best /= finite.max(1) as f64;
    mk.complexity = top.complexity;
    mk.finite_rate = top.finite_rate;
    mk.top1_best = top.top1_best;
    (top, mk)
}

pub fn markdown(rows: &[ProbeRow]) -> String {
    let mut s = String::from("| Predictor | Bin | Records | Complexity (rad/s) | Target ADE (m) | Target FDE (m) | Top-1 is best | Finite rate |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    for r in rows {
        s += &format!("| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n", r.method, r.bin, r.records, r.complexity, r.ade, r.fde, r.top1_best, r.finite_rate);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complexity_is_zero_on_a_line_and_the_turn_rate_on_a_circle() {
        let line: Vec<Vec3> = (0..64).map(|i| Vec3::new(i as f32 * 0.3, 0.0, 0.0)).collect();
        assert!(complexity(&line, 0.2) < 1e-6);
        let w = 0.3f32;
        let circle: Vec<Vec3> = (0..64).map(|i| { let a = w * 0.2 * i as f32; Vec3::new(5.0 * a.sin(), 5.0 - 5.0 * a.cos(), 0.0) }).collect();
        let c = complexity(&circle, 0.2);
        assert!((c - w).abs() < 0.03, "{c}");
    }
}
