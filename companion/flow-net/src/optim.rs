//! AdamW with global-norm gradient clipping; its moments are plain variables so a checkpoint can
//! store and restore them (exact resume).
use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

pub struct AdamW {
    pub params: Vec<(String, Var)>,
    pub m: Vec<Var>,
    pub v: Vec<Var>,
    pub t: usize,
    pub lr: f64,
    pub weight_decay: f64,
    pub clip: f64,
}

const B1: f64 = 0.9;
const B2: f64 = 0.999;
const EPS: f64 = 1e-8;

impl AdamW {
    pub fn new(
        mut params: Vec<(String, Var)>,
        lr: f64,
        weight_decay: f64,
        clip: f64,
    ) -> Result<Self> {
        params.sort_by(|a, b| a.0.cmp(&b.0));
        let zeros = |p: &Var| Var::zeros(p.dims(), p.dtype(), p.device());
        let m = params
            .iter()
            .map(|(_, p)| zeros(p))
            .collect::<Result<_>>()?;
        let v = params
            .iter()
            .map(|(_, p)| zeros(p))
            .collect::<Result<_>>()?;
        Ok(AdamW {
            params,
            m,
            v,
            t: 0,
            lr,
            weight_decay,
            clip,
        })
    }

    /// One update; returns the gradient norm before clipping.
    pub fn step(&mut self, grads: &GradStore) -> Result<f32> {
        let mut sq = 0f64;
        for (_, p) in &self.params {
            if let Some(g) = grads.get(p.as_tensor()) {
                sq += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
            }
        }
        let norm = sq.sqrt();
        let scale = if norm.is_finite() && norm > self.clip {
            self.clip / norm
        } else {
            1.0
        };
        if !norm.is_finite() {
            return Ok(norm as f32); // skip a non-finite step
        }
        self.t += 1;
        let (c1, c2) = (1.0 - B1.powi(self.t as i32), 1.0 - B2.powi(self.t as i32));
        for (i, (_, p)) in self.params.iter().enumerate() {
            let Some(g) = grads.get(p.as_tensor()) else {
                continue;
            };
            let g = (g * scale)?;
            let m = ((self.m[i].as_tensor() * B1)? + (&g * (1.0 - B1))?)?;
            let v = ((self.v[i].as_tensor() * B2)? + (g.sqr()? * (1.0 - B2))?)?;
            let upd = ((&m / c1)? / ((&v / c2)?.sqrt()? + EPS)?)?;
            let new: Tensor =
                ((p.as_tensor() * (1.0 - self.lr * self.weight_decay))? - (upd * self.lr)?)?;
            p.set(&new)?;
            self.m[i].set(&m)?;
            self.v[i].set(&v)?;
        }
        Ok(norm as f32)
    }
}
