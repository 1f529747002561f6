//! Structure-aware MAVLink ingress: (message id, payload) past the CRC gate a raw-byte fuzzer rarely
//! passes → `MavMessage::parse` (both versions) → `mavlink_link::apply` into `VehicleState`.
//! Bytes: [flags: bit 7 = MAVLink 1, bit 6 = any id (else one of the ids we use)] [id, 3 bytes LE]
//! [sysid] [compid] [payload...]. Invariant: the folded state stays finite.
//! The decode + invariant checks live in `fafp_fuzz_checks::mavlink_message` (companion/fuzz-checks), shared with
//! the CI corpus replay / seeded mutation smoke test.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| fafp_fuzz_checks::mavlink_message(data));
