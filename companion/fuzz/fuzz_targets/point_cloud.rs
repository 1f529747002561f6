//! `<prefix>/lidar/points` protobuf `foxglove.PointCloud` from Zenoh → `codec::cloud::decode_cloud`,
//! with the default point limit and a tiny one (the size checks). Invariants: accepted clouds hold only
//! finite world points, never more than the limit, and the dropped count adds up.
#![no_main]
use fafp_runtime::codec::cloud::decode_cloud;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for max_points in [200_000usize, 3] {
        if let Ok(c) = decode_cloud(data, max_points) {
            assert!(c.points.len() + c.dropped_non_finite <= max_points, "more points than the limit");
            assert!(c.points.iter().all(|p| p.iter().all(|x| x.is_finite())), "non-finite world point");
            assert!(c.sensor.iter().all(|x| x.is_finite()), "non-finite sensor pose");
            assert!(c.stamp.is_finite() && c.stamp >= 0.0);
        }
    }
});
