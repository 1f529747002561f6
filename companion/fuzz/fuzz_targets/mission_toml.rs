//! Mission TOML (`fafp_bench::mission::Mission::from_toml`, what `companion run --mission` and
//! `companion scene` read). Invariants: an accepted mission validates again and survives a TOML round
//! trip unchanged.
//! The decode + invariant checks live in `fafp_fuzz_checks::mission_toml` (companion/fuzz-checks), shared with
//! the CI corpus replay / seeded mutation smoke test.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| fafp_fuzz_checks::mission_toml(data));
