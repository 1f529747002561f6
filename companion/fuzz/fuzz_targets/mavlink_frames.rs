//! Raw MAVLink bytes as they arrive on the UDP socket → the companion's receive path
//! (`mavlink_link::ingest_bytes`: frame search + CRC, signing policy, decode, fold into
//! `VehicleState`), without and with signing required. Invariants: with signing nothing unsigned is
//! applied (a fuzzer cannot forge SHA-256), and the folded state stays finite.
//! The decode + invariant checks live in `fafp_fuzz_checks::mavlink_frames` (companion/fuzz-checks), shared with
//! the CI corpus replay / seeded mutation smoke test.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| fafp_fuzz_checks::mavlink_frames(data));
