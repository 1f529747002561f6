//! `direct-chase`: the naive follower used to calibrate benchmark difficulty. Each replan it flies a
//! straight line at top speed toward a stand-off point in front of the *current* target (no
//! prediction, no obstacle handling), holding the flight altitude.
use fafp_types::error::Result;
use fafp_types::planner::{Planner, PlannerInput};
use fafp_types::Vec3;

pub struct DirectChase {
    /// Stand-off distance from the target (m).
    pub standoff: f32,
}

impl Default for DirectChase {
    fn default() -> Self {
        DirectChase { standoff: super::FOLLOW_DISTANCE }
    }
}

impl Planner for DirectChase {
    fn name(&self) -> &str {
        "direct-chase"
    }

    fn plan(&mut self, input: &PlannerInput) -> Result<Vec<Vec3>> {
        let target = *input.target_history.last().unwrap_or(&Vec3::zeros());
        let mut goal = Vec3::new(target.x, target.y, input.limits.altitude);
        let flat = Vec3::new(goal.x, goal.y, 0.0);
        if flat.norm() > self.standoff {
            let back = flat.normalize() * self.standoff;
            goal.x -= back.x;
            goal.y -= back.y;
        } else {
            goal.x = 0.0;
            goal.y = 0.0;
        }
        let step = input.limits.max_speed * input.dt;
        let mut p = Vec3::zeros();
        Ok((0..input.horizon)
            .map(|_| {
                let d = goal - p;
                p += if d.norm() > step { d.normalize() * step } else { d };
                p
            })
            .collect())
    }
}
