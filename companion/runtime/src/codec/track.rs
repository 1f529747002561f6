//! `<prefix>/target/track`: one target observation as UTF-8 JSON
//! `{"stamp": s, "frame": "enu", "position": [x,y,z], "velocity": [vx,vy,vz], "id": 0}`.
//! Unknown fields are ignored; missing, mistyped or non-finite ones reject the sample.
use super::Reject;
use fafp_types::Vec3;
use serde_json::Value;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackObs {
    /// Measurement time, Unix seconds.
    pub stamp: f64,
    pub position: Vec3,
    pub velocity: Vec3,
    pub id: i64,
}

pub fn decode_track(bytes: &[u8]) -> Result<TrackObs, Reject> {
    let text = std::str::from_utf8(bytes).map_err(|_| Reject::Malformed)?;
    let v: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        // Python's json.dumps writes NaN/Infinity, which is not JSON: call it what it is.
        Err(_) if text.contains("NaN") || text.contains("Infinity") => return Err(Reject::NonFinite),
        Err(e) if e.is_eof() => return Err(Reject::Truncated),
        Err(e) if e.to_string().contains("out of range") => return Err(Reject::NonFinite), // e.g. 1e999
        Err(_) => return Err(Reject::Malformed),
    };
    let obj = v.as_object().ok_or(Reject::WrongSchema)?;
    let stamp = obj.get("stamp").and_then(Value::as_f64).ok_or(Reject::WrongSchema)?;
    let frame = obj.get("frame").and_then(Value::as_str).ok_or(Reject::WrongSchema)?;
    let position = vec3(obj.get("position"))?;
    let velocity = vec3(obj.get("velocity"))?;
    let id = match obj.get("id") {
        None | Some(Value::Null) => 0,
        Some(x) => x.as_i64().ok_or(Reject::WrongSchema)?,
    };
    if frame != "enu" {
        return Err(Reject::WrongFrame);
    }
    if !stamp.is_finite() || !(position.iter().chain(velocity.iter()).all(|x| x.is_finite())) {
        return Err(Reject::NonFinite);
    }
    Ok(TrackObs { stamp, position, velocity, id })
}

fn vec3(v: Option<&Value>) -> Result<Vec3, Reject> {
    let a = v.and_then(Value::as_array).ok_or(Reject::WrongSchema)?;
    if a.len() != 3 {
        return Err(Reject::WrongSchema);
    }
    let mut out = [0.0f32; 3];
    for (o, x) in out.iter_mut().zip(a) {
        let f = x.as_f64().ok_or(Reject::WrongSchema)?;
        // f64 values beyond f32 range become ±inf here and are caught as non-finite.
        *o = f as f32;
    }
    Ok(Vec3::from(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOLDEN: &str = r#"{"stamp": 1765630000.125, "frame": "enu", "position": [1.0, 2.0, 2.5], "velocity": [0.5, -0.25, 0.0], "id": 3, "extra": "ignored"}"#;

    #[test]
    fn golden() {
        let t = decode_track(GOLDEN.as_bytes()).unwrap();
        assert_eq!(t.stamp, 1765630000.125);
        assert_eq!(t.position, Vec3::new(1.0, 2.0, 2.5));
        assert_eq!(t.velocity, Vec3::new(0.5, -0.25, 0.0));
        assert_eq!(t.id, 3);
        let no_id = r#"{"stamp": 1.0, "frame": "enu", "position": [0,0,0], "velocity": [0,0,0]}"#;
        assert_eq!(decode_track(no_id.as_bytes()).unwrap().id, 0);
    }

    #[test]
    fn corrupted_inputs_are_classified() {
        let cases: &[(&[u8], Reject)] = &[
            (b"\xff\xfe\x00", Reject::Malformed),
            (b"not json", Reject::Malformed),
            (&GOLDEN.as_bytes()[..40], Reject::Truncated),
            (b"", Reject::Truncated),
            (b"[1,2,3]", Reject::WrongSchema),
            (br#"{"stamp": 1.0, "frame": "enu", "position": [0,0], "velocity": [0,0,0]}"#, Reject::WrongSchema),
            (br#"{"stamp": "1", "frame": "enu", "position": [0,0,0], "velocity": [0,0,0]}"#, Reject::WrongSchema),
            (br#"{"frame": "enu", "position": [0,0,0], "velocity": [0,0,0]}"#, Reject::WrongSchema),
            (br#"{"stamp": 1.0, "frame": "ned", "position": [0,0,0], "velocity": [0,0,0]}"#, Reject::WrongFrame),
            (br#"{"stamp": 1.0, "frame": "enu", "position": [NaN,0,0], "velocity": [0,0,0]}"#, Reject::NonFinite),
            (br#"{"stamp": 1.0, "frame": "enu", "position": [0,0,0], "velocity": [Infinity,0,0]}"#, Reject::NonFinite),
            (br#"{"stamp": 1.0, "frame": "enu", "position": [1e39,0,0], "velocity": [0,0,0]}"#, Reject::NonFinite),
            (br#"{"stamp": 1e999, "frame": "enu", "position": [0,0,0], "velocity": [0,0,0]}"#, Reject::NonFinite),
        ];
        for (bytes, want) in cases {
            assert_eq!(decode_track(bytes), Err(*want), "{}", String::from_utf8_lossy(bytes));
        }
    }
}
