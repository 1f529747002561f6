//! Pure decoders of outside bytes and the bookkeeping of what they reject. No I/O: the Zenoh
//! callbacks hand bytes in, get a typed observation or a [`Reject`] out.
//!
//! | module | in | out |
//! |---|---|---|
//! | [`track`] | `<prefix>/target/track` JSON | [`track::TrackObs`] (scene ENU) |
//! | [`cloud`] | `<prefix>/lidar/points` protobuf `foxglove.PointCloud` | [`cloud::CloudObs`] (world ENU points) |
//! | [`plan_msg`] | a timed plan | protobuf `foxglove.PosesInFrame` |
pub mod cloud;
pub mod plan_msg;
pub mod track;

use std::collections::BTreeMap;

/// Why an input was refused. Every variant is counted under [`Reject::as_str`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Reject {
    /// Not parseable at all (not UTF-8 / JSON / protobuf).
    Malformed,
    /// Ends early (JSON EOF, point data not a multiple of the stride).
    Truncated,
    /// Parses, but fields are missing or of the wrong type.
    WrongSchema,
    /// `frame` / `frame_id` is not `enu`.
    WrongFrame,
    /// NaN or ±Inf in a field that must be finite.
    NonFinite,
    /// Sensor pose missing or with a zero quaternion.
    BadPose,
    /// A cloud with no points (only when `reject_empty_clouds`).
    Empty,
    /// More points than `max_cloud_points`.
    TooLarge,
    /// Stamp not newer than the last accepted one of this stream.
    StampBackwards,
    /// Stamp further in the future than `max_future_s`.
    StampFuture,
}

impl Reject {
    pub fn as_str(&self) -> &'static str {
        match self {
            Reject::Malformed => "malformed",
            Reject::Truncated => "truncated",
            Reject::WrongSchema => "wrong_schema",
            Reject::WrongFrame => "wrong_frame",
            Reject::NonFinite => "non_finite",
            Reject::BadPose => "bad_pose",
            Reject::Empty => "empty",
            Reject::TooLarge => "too_large",
            Reject::StampBackwards => "stamp_backwards",
            Reject::StampFuture => "stamp_future",
        }
    }
}

/// Monotonic-stamp check of one input stream: each accepted stamp must be newer than the last.
#[derive(Clone, Debug, Default)]
pub struct StampGate {
    last: Option<f64>,
}

impl StampGate {
    /// Accept `stamp` (and remember it) or say why not. `now` and `stamp` on the same clock.
    pub fn check(&mut self, stamp: f64, now: f64, max_future: f64) -> Result<(), Reject> {
        if stamp > now + max_future {
            return Err(Reject::StampFuture);
        }
        if self.last.is_some_and(|l| stamp <= l) {
            return Err(Reject::StampBackwards);
        }
        self.last = Some(stamp);
        Ok(())
    }

    pub fn last(&self) -> Option<f64> {
        self.last
    }
}

/// Counts rejections per `stream/reason` and decides which to log: the first of a burst, where a
/// burst ends after `quiet_s` without that key.
#[derive(Clone, Debug)]
pub struct RejectLog {
    pub counts: BTreeMap<String, u64>,
    last_seen: BTreeMap<String, f64>,
    quiet_s: f64,
}

impl RejectLog {
    pub fn new(quiet_s: f64) -> Self {
        RejectLog { counts: BTreeMap::new(), last_seen: BTreeMap::new(), quiet_s }
    }

    /// Count one rejection; true when it opens a new burst (log it).
    pub fn record(&mut self, stream: &str, reason: Reject, now: f64) -> bool {
        let key = format!("{stream}/{}", reason.as_str());
        *self.counts.entry(key.clone()).or_insert(0) += 1;
        let new_burst = self.last_seen.get(&key).is_none_or(|t| now - t > self.quiet_s);
        self.last_seen.insert(key, now);
        new_burst
    }

    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_must_increase_and_not_be_future() {
        let mut g = StampGate::default();
        assert!(g.check(10.0, 10.0, 0.5).is_ok());
        assert_eq!(g.check(10.0, 10.1, 0.5), Err(Reject::StampBackwards));
        assert_eq!(g.check(9.0, 10.1, 0.5), Err(Reject::StampBackwards));
        assert_eq!(g.check(20.0, 10.1, 0.5), Err(Reject::StampFuture));
        assert!(g.check(10.2, 10.1, 0.5).is_ok());
        assert_eq!(g.last(), Some(10.2));
    }

    #[test]
    fn burst_logged_once() {
        let mut l = RejectLog::new(1.0);
        assert!(l.record("track", Reject::NonFinite, 0.0));
        assert!(!l.record("track", Reject::NonFinite, 0.5));
        assert!(!l.record("track", Reject::NonFinite, 1.2));
        assert!(l.record("track", Reject::Malformed, 1.2));
        assert!(l.record("track", Reject::NonFinite, 3.0));
        assert_eq!(l.counts["track/non_finite"], 4);
        assert_eq!(l.total(), 5);
    }
}
