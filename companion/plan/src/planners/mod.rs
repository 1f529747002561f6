//! The hand-designed planners: the paper's Future-MPC reference and two diagnostic baselines. A new
//! planner is one file here plus one line in [`make`].
//!
//! | name | what it is |
//! |---|---|
//! | `direct-chase` | naive: flies straight at the current target at top speed, no obstacle handling |
//! | `follow-prior` | obstacle-blind: tracks the predicted target path 2 m behind under the speed / acceleration limits (the flow planners' normalisation centre; a diagnostic baseline) |
//! | `future-mpc` | the paper's hand-designed reference: sampling-based MPC (CEM) over the predicted target future with fitted-cylinder clearance |
//!
//! The learned flow planners live in their own crate and register through the app.
pub mod direct_chase;
pub mod follow_prior;
pub mod future_mpc;

use fafp_types::planner::Planner;

/// Horizontal follow distance every following planner aims for (m). Shared so that no method gets a
/// tracking advantage from a different stand-off.
pub const FOLLOW_DISTANCE: f32 = 2.0;

/// Names of the planners this crate can build.
pub const NAMES: [&str; 3] = ["direct-chase", "follow-prior", "future-mpc"];

/// Build a planner of this crate by name.
pub fn make(name: &str) -> Option<Box<dyn Planner>> {
    match name {
        "direct-chase" => Some(Box::new(direct_chase::DirectChase::default())),
        "follow-prior" => Some(Box::new(follow_prior::FollowPrior)),
        "future-mpc" => Some(Box::new(future_mpc::FutureMpc::default())),
        _ => None,
    }
}
