//! `companion run --config` TOML (`CompanionConfig::from_toml`) and the MAVLink signing key file
//! parser. Invariants: an accepted config validates again and survives a TOML round trip unchanged;
//! an accepted key file is exactly 64 hex characters after trimming.
//! The decode + invariant checks live in `fafp_fuzz_checks::runtime_config` (companion/fuzz-checks), shared with
//! the CI corpus replay / seeded mutation smoke test.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| fafp_fuzz_checks::runtime_config(data));
