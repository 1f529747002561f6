//! `<prefix>/target/track` JSON from Zenoh → `codec::track::decode_track`. Invariant: an accepted
//! observation is finite (what the planner relies on).
#![no_main]
use fafp_runtime::codec::track::decode_track;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(t) = decode_track(data) {
        assert!(t.stamp.is_finite(), "accepted non-finite stamp");
        assert!(t.position.iter().chain(t.velocity.iter()).all(|x| x.is_finite()), "accepted non-finite vector");
    }
});
