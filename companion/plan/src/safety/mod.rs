//! The safety geometry every method shares: the obstacle models fitted to the perceived points
//! ([`cylinder_fit`], [`clearance`]) that RSEPSS, the prefix guard, Future-MPC and the plan shaping
//! measure against, the edge of seen space as one more surface ([`seen_space`]), and the
//! flyability check a plan's executable prefix passes ([`feasibility`]).
pub mod clearance;
pub mod cylinder_fit;
pub mod feasibility;
pub mod seen_space;
