//! `follow-prior`: the obstacle-blind follow prior alone (the centre the flow planners are
//! normalised around; see [`crate::follow_prior`]). A diagnostic baseline: what the learned
//! planners add on top of it is the obstacle handling they learned from the expert.
use fafp_types::error::Result;
use crate::follow_prior::{follow_prior, lagged_reference};
use fafp_types::planner::{Planner, PlannerInput};
use fafp_types::Vec3;

#[derive(Default)]
pub struct FollowPrior;

impl Planner for FollowPrior {
    fn name(&self) -> &str {
        "follow-prior"
    }

    fn plan(&mut self, input: &PlannerInput) -> Result<Vec<Vec3>> {
        let path = lagged_reference(input, super::FOLLOW_DISTANCE);
        Ok(follow_prior(input.uav.position, input.uav.velocity, &path, input.dt, &input.limits))
    }
}
