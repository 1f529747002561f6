//! `<prefix>/target/track` JSON from Zenoh → `codec::track::decode_track`. Invariant: an accepted
//! observation is finite (what the planner relies on).
//! The decode + invariant checks live in `fafp_fuzz_checks::track_json` (companion/fuzz-checks), shared with
//! the CI corpus replay / seeded mutation smoke test.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| fafp_fuzz_checks::track_json(data));
