//! `<prefix>/lidar/points` protobuf `foxglove.PointCloud` from Zenoh → `codec::cloud::decode_cloud`,
//! with the default point limit and a tiny one (the size checks). Invariants: accepted clouds hold only
//! finite world points, never more than the limit, and the dropped count adds up.
//! The decode + invariant checks live in `fafp_fuzz_checks::point_cloud` (companion/fuzz-checks), shared with
//! the CI corpus replay / seeded mutation smoke test.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| fafp_fuzz_checks::point_cloud(data));
