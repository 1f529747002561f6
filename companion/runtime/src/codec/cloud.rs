//! `<prefix>/lidar/points`: protobuf `foxglove.PointCloud`, `frame_id = "enu"`, points relative to
//! `pose` (the sensor pose in the scene frame). We need `x`, `y`, `z` fields (FLOAT32 or FLOAT64, any
//! offset inside the stride); extra fields are ignored. Points are returned in the world frame.
//! Non-finite points (no return), and finite ones whose world coordinates overflow f32, are dropped
//! and counted; a cloud whose points are all non-finite, or whose pose is, is rejected.
use super::Reject;
use fafp_types::Vec3;
use foxglove::messages::PointCloud;
use nalgebra::{Quaternion, UnitQuaternion};
use prost::Message;

const FLOAT32: i32 = 7;
const FLOAT64: i32 = 8;
/// Largest stride we accept per point (bytes): bounds the raw payload before protobuf decoding.
const MAX_STRIDE: usize = 64;

#[derive(Clone, Debug, PartialEq)]
pub struct CloudObs {
    /// Measurement time, Unix seconds.
    pub stamp: f64,
    /// Sensor position (world ENU).
    pub sensor: Vec3,
    /// Heading of the sensor's forward (x) axis in the horizontal plane (rad, ENU, from +x).
    pub heading: f32,
    /// Finite points, world ENU.
    pub points: Vec<Vec3>,
    /// Points dropped for NaN/Inf coordinates.
    pub dropped_non_finite: usize,
}

pub fn decode_cloud(bytes: &[u8], max_points: usize) -> Result<CloudObs, Reject> {
    // Refuse a huge payload before prost copies it.
    if bytes.len() > max_points.saturating_mul(MAX_STRIDE).saturating_add(4096) {
        return Err(Reject::TooLarge);
    }
    let pc = PointCloud::decode(bytes).map_err(|_| Reject::Malformed)?;
    let ts = pc.timestamp.ok_or(Reject::WrongSchema)?;
    let stamp = ts.sec() as f64 + ts.nsec() as f64 * 1e-9;
    if pc.frame_id != "enu" {
        return Err(Reject::WrongFrame);
    }
    let stride = pc.point_stride as usize;
    let field = |n: &str| -> Result<(usize, i32), Reject> {
        let f = pc.fields.iter().find(|f| f.name == n).ok_or(Reject::WrongSchema)?;
        let size = match f.r#type {
            FLOAT32 => 4,
            FLOAT64 => 8,
            _ => return Err(Reject::WrongSchema),
        };
        if stride == 0 || stride > MAX_STRIDE || f.offset as usize + size > stride {
            return Err(Reject::WrongSchema);
        }
        Ok((f.offset as usize, f.r#type))
    };
    let axes = [field("x")?, field("y")?, field("z")?];
    if pc.data.len() % stride != 0 {
        return Err(Reject::Truncated);
    }
    let n = pc.data.len() / stride;
    if n > max_points {
        return Err(Reject::TooLarge);
    }
    let pose = pc.pose.ok_or(Reject::BadPose)?;
    let (p, q) = (pose.position.ok_or(Reject::BadPose)?, pose.orientation.ok_or(Reject::BadPose)?);
    let sensor = Vec3::new(p.x as f32, p.y as f32, p.z as f32);
    let quat = Quaternion::new(q.w as f32, q.x as f32, q.y as f32, q.z as f32);
    if !sensor.iter().chain(quat.coords.iter()).all(|x| x.is_finite()) {
        return Err(Reject::NonFinite);
    }
    if quat.norm() < 1e-6 {
        return Err(Reject::BadPose);
    }
    let rot = UnitQuaternion::from_quaternion(quat);
    let mut points = Vec::with_capacity(n);
    let mut dropped = 0;
    for chunk in pc.data.chunks_exact(stride) {
        let c = axes.map(|(off, ty)| read(chunk, off, ty));
        let local = Vec3::new(c[0], c[1], c[2]);
        // A finite but huge local point (e.g. 2^127) can overflow to ±inf/NaN in the rotation or the
        // offset (found by fuzzing, docs/RELIABILITY.md): the world point is checked too.
        let world = sensor + rot * local;
        if local.iter().chain(world.iter()).all(|x| x.is_finite()) {
            points.push(world);
        } else {
            dropped += 1;
        }
    }
    if n > 0 && points.is_empty() {
        return Err(Reject::NonFinite);
    }
    let forward = rot * Vec3::x();
    let heading = forward.y.atan2(forward.x);
    Ok(CloudObs { stamp, sensor, heading, points, dropped_non_finite: dropped })
}

/// Little-endian read; bounds were checked against the stride.
fn read(chunk: &[u8], off: usize, ty: i32) -> f32 {
    if ty == FLOAT64 {
        let mut b = [0u8; 8];
        b.copy_from_slice(&chunk[off..off + 8]);
        f64::from_le_bytes(b) as f32
    } else {
        let mut b = [0u8; 4];
        b.copy_from_slice(&chunk[off..off + 4]);
        f32::from_le_bytes(b)
    }
}

/// Encode world-relative points as the wire format (tests, the bench publisher, tools).
pub fn encode_cloud(stamp: f64, sensor: [f64; 3], quat_wxyz: [f64; 4], rel_points: &[[f32; 3]]) -> Vec<u8> {
    use foxglove::messages::{PackedElementField, Pose, Quaternion as FQ, Timestamp, Vector3};
    let mut data = Vec::with_capacity(rel_points.len() * 12);
    for p in rel_points {
        for c in p {
            data.extend_from_slice(&c.to_le_bytes());
        }
    }
    let field = |name: &str, offset| PackedElementField { name: name.into(), offset, r#type: FLOAT32 };
    let (sec, nsec) = split_stamp(stamp);
    let pc = PointCloud {
        timestamp: Some(Timestamp::new(sec, nsec)),
        frame_id: "enu".into(),
        pose: Some(Pose {
            position: Some(Vector3 { x: sensor[0], y: sensor[1], z: sensor[2] }),
            orientation: Some(FQ { w: quat_wxyz[0], x: quat_wxyz[1], y: quat_wxyz[2], z: quat_wxyz[3] }),
        }),
        point_stride: 12,
        fields: vec![field("x", 0), field("y", 4), field("z", 8)],
        data: data.into(),
    };
    pc.encode_to_vec()
}

/// Unix seconds → (sec, nsec), clamped to the u32 range foxglove.Timestamp holds.
pub fn split_stamp(stamp: f64) -> (u32, u32) {
    let s = stamp.max(0.0);
    let sec = s.floor().min(u32::MAX as f64);
    let nsec = ((s - sec) * 1e9).round().clamp(0.0, 999_999_999.0);
    (sec as u32, nsec as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::messages::{PackedElementField, Pose, Vector3};

    const I: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

    fn base() -> PointCloud {
        PointCloud::decode(encode_cloud(100.5, [1.0, 2.0, 3.0], I, &[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]).as_slice()).unwrap()
    }

    #[test]
    fn golden_points_relative_to_pose() {
        // 90° yaw about z: sensor x → world y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let b = encode_cloud(100.5, [1.0, 2.0, 3.0], [h, 0.0, 0.0, h], &[[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]);
        let c = decode_cloud(&b, 1000).unwrap();
        assert!((c.stamp - 100.5).abs() < 1e-6);
        assert_eq!(c.sensor, Vec3::new(1.0, 2.0, 3.0));
        assert!((c.points[0] - Vec3::new(1.0, 3.0, 3.0)).norm() < 1e-5);
        assert!((c.points[1] - Vec3::new(1.0, 2.0, 2.0)).norm() < 1e-5);
    }

    #[test]
    fn float64_fields_and_extra_fields() {
        let mut pc = base();
        let mut data = vec![];
        for p in [[1.0f64, 2.0, 3.0]] {
            for c in p {
                data.extend_from_slice(&c.to_le_bytes());
            }
            data.extend_from_slice(&[0u8; 4]); // intensity
        }
        pc.point_stride = 28;
        pc.fields = ["x", "y", "z"].iter().enumerate().map(|(i, n)| PackedElementField { name: (*n).into(), offset: 8 * i as u32, r#type: FLOAT64 }).collect();
        pc.fields.push(PackedElementField { name: "intensity".into(), offset: 24, r#type: FLOAT32 });
        pc.data = data.into();
        let c = decode_cloud(&pc.encode_to_vec(), 10).unwrap();
        assert!((c.points[0] - Vec3::new(2.0, 4.0, 6.0)).norm() < 1e-6);
    }

    #[test]
    fn corrupted_inputs_are_classified() {
        let good = encode_cloud(100.5, [0.0; 3], I, &[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]);
        assert!(decode_cloud(&good, 10).is_ok());
        // truncated protobuf (cut inside the data bytes)
        assert_eq!(decode_cloud(&good[..good.len() - 3], 10), Err(Reject::Malformed));
        assert_eq!(decode_cloud(b"\xff\xff\xff\xff\xff", 10), Err(Reject::Malformed));
        // point data not a multiple of the stride
        let mut pc = base();
        pc.data = pc.data.slice(..20);
        assert_eq!(decode_cloud(&pc.encode_to_vec(), 10), Err(Reject::Truncated));
        // a target-track JSON sent to the lidar key
        let json = br#"{"stamp": 1.0, "frame": "enu", "position": [0,0,0], "velocity": [0,0,0]}"#;
        assert!(matches!(decode_cloud(json, 10), Err(Reject::Malformed | Reject::WrongSchema)));
        // wrong schema: missing z / integer type / zero stride
        let mut pc = base();
        pc.fields.pop();
        assert_eq!(decode_cloud(&pc.encode_to_vec(), 10), Err(Reject::WrongSchema));
        let mut pc = base();
        pc.fields[0].r#type = 1;
        assert_eq!(decode_cloud(&pc.encode_to_vec(), 10), Err(Reject::WrongSchema));
        let mut pc = base();
        pc.point_stride = 0;
        assert_eq!(decode_cloud(&pc.encode_to_vec(), 10), Err(Reject::WrongSchema));
        let mut pc = base();
        pc.timestamp = None;
        assert_eq!(decode_cloud(&pc.encode_to_vec(), 10), Err(Reject::WrongSchema));
        let mut pc = base();
        pc.frame_id = "map".into();
        assert_eq!(decode_cloud(&pc.encode_to_vec(), 10), Err(Reject::WrongFrame));
        // pose
        let mut pc = base();
        pc.pose = None;
        assert_eq!(decode_cloud(&pc.encode_to_vec(), 10), Err(Reject::BadPose));
        let zero_q = encode_cloud(1.0, [0.0; 3], [0.0; 4], &[[1.0, 0.0, 0.0]]);
        assert_eq!(decode_cloud(&zero_q, 10), Err(Reject::BadPose));
        let mut pc = base();
        pc.pose = Some(Pose { position: Some(Vector3 { x: f64::NAN, y: 0.0, z: 0.0 }), ..pc.pose.unwrap() });
        assert_eq!(decode_cloud(&pc.encode_to_vec(), 10), Err(Reject::NonFinite));
    }

    #[test]
    fn nan_points_dropped_all_nan_rejected() {
        let b = encode_cloud(1.0, [0.0; 3], I, &[[f32::NAN, 0.0, 0.0], [1.0, 1.0, 1.0], [0.0, f32::INFINITY, 0.0]]);
        let c = decode_cloud(&b, 10).unwrap();
        assert_eq!((c.points.len(), c.dropped_non_finite), (1, 2));
        let b = encode_cloud(1.0, [0.0; 3], I, &[[f32::NAN, 0.0, 0.0]]);
        assert_eq!(decode_cloud(&b, 10), Err(Reject::NonFinite));
    }

    /// Fuzzing regression (scripts/fuzz point_cloud, crash-def52cbb…): a finite local point at 2^127
    /// with a 180° yaw overflowed to a non-finite *world* point, which was accepted.
    #[test]
    fn finite_points_that_overflow_in_the_transform_are_dropped() {
        const CRASH: [u8; 125] = [
            0x0a, 0x0b, 0x08, 0xb0, 0xc0, 0xf5, 0xc9, 0x06, 0x10, 0xc0, 0xb2, 0xcd, 0x3b, 0x12, 0x03, 0x65, 0x6e, 0x75,
            0x1a, 0x1f, 0x0a, 0x09, 0x19, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x04, 0x40, 0x12, 0x12, 0x19, 0xf0, 0x05,
            0x4b, 0x74, 0xe8, 0xae, 0xde, 0xbf, 0x29, 0x50, 0x7d, 0x5b, 0x06, 0x28, 0x15, 0xec, 0x3f, 0x25, 0x0c, 0x00,
            0x00, 0x00, 0x2a, 0x05, 0x0a, 0x01, 0x78, 0x18, 0x07, 0x2a, 0x0a, 0x0a, 0x01, 0x79, 0x15, 0x04, 0x00, 0x00,
            0x00, 0x18, 0x07, 0x2a, 0x0a, 0x0a, 0x01, 0x7a, 0x15, 0x08, 0x00, 0x00, 0x00, 0x18, 0x07, 0x32, 0x24, 0x00,
            0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, 0x00, 0x00, 0x00, 0x00, 0x7f, 0x00, 0x00, 0x00,
            0x40, 0x00, 0x00, 0x00, 0xbf, 0x00, 0x00, 0x40, 0x40, 0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x80, 0x3e,
        ];
        for (bytes, kept) in [
            (CRASH.to_vec(), 2),
            // The same in words: yaw 180° (quaternion without w), one point at x = 2^127.
            (encode_cloud(1.0, [0.0, 0.0, 2.5], [0.0, 0.0, 0.0, -0.4794], &[[1.0, 0.0, 0.0], [2f32.powi(127), 2.0, -0.5]]), 1),
        ] {
            let c = decode_cloud(&bytes, 10).unwrap();
            assert!(c.points.iter().all(|p| p.iter().all(|x| x.is_finite())), "{:?}", c.points);
            assert_eq!((c.points.len(), c.dropped_non_finite), (kept, 1));
        }
        let all_huge = encode_cloud(1.0, [0.0; 3], [0.0, 0.0, 0.0, 1.0], &[[f32::MAX, 0.0, 0.0]]);
        assert_eq!(decode_cloud(&all_huge, 10), Err(Reject::NonFinite));
    }

    #[test]
    fn empty_and_huge_clouds() {
        let c = decode_cloud(&encode_cloud(1.0, [0.0; 3], I, &[]), 10).unwrap();
        assert!(c.points.is_empty());
        let pts = vec![[1.0f32, 2.0, 3.0]; 11];
        assert_eq!(decode_cloud(&encode_cloud(1.0, [0.0; 3], I, &pts), 10), Err(Reject::TooLarge));
        // 1 M points against the default cap: refused before decoding the data
        let big = encode_cloud(1.0, [0.0; 3], I, &vec![[1.0f32, 2.0, 3.0]; 1_000_000]);
        let t = std::time::Instant::now();
        assert_eq!(decode_cloud(&big, 200_000), Err(Reject::TooLarge));
        assert!(t.elapsed().as_millis() < 50);
    }

    #[test]
    fn stamp_split() {
        assert_eq!(split_stamp(12.25), (12, 250_000_000));
        assert_eq!(split_stamp(-1.0), (0, 0));
    }
}
