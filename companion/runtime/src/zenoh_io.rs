//! Zenoh session, input subscribers and monitoring publishers (zenoh 1.x, sync API). Callbacks
//! only decode and store ([`crate::inputs::InputStore`]); nothing here plans or blocks for long.
//!
//! | key | dir | payload |
//! |---|---|---|
//! | `<prefix>/target/track` | in | JSON track observation |
//! | `<prefix>/lidar/points` | in | protobuf `foxglove.PointCloud` |
//! | `<prefix>/status` | out | JSON status, `monitor.status_hz` |
//! | `<prefix>/setpoint` | out | JSON latest setpoint, `monitor.status_hz` |
//! | `<prefix>/plan` | out | protobuf `foxglove.PosesInFrame`, every new plan (~1.25 Hz) |
use crate::config::ZenohCfg;
use crate::error::{Result, RuntimeError};
use crate::inputs::Ingest;
use crate::mcap_log::Topic;
use crate::shared::{lock, Shared};
use std::sync::Arc;
use zenoh::pubsub::Subscriber;
use zenoh::{Config, Session, Wait};

fn zerr(e: impl std::fmt::Display) -> RuntimeError {
    RuntimeError::Zenoh(e.to_string())
}

/// Zenoh config from ours: mode, endpoints, multicast scouting.
pub fn config(cfg: &ZenohCfg) -> Result<Config> {
    let mut c = Config::default();
    let set = |c: &mut Config, k: &str, v: String| c.insert_json5(k, &v).map_err(|e| zerr(format!("{k}: {e}")));
    set(&mut c, "mode", serde_json::to_string(&cfg.mode).map_err(zerr)?)?;
    set(&mut c, "scouting/multicast/enabled", cfg.multicast_scouting.to_string())?;
    if !cfg.connect.is_empty() {
        set(&mut c, "connect/endpoints", serde_json::to_string(&cfg.connect).map_err(zerr)?)?;
    }
    if !cfg.listen.is_empty() {
        set(&mut c, "listen/endpoints", serde_json::to_string(&cfg.listen).map_err(zerr)?)?;
    }
    Ok(c)
}

pub fn open(cfg: &ZenohCfg) -> Result<Session> {
    zenoh::open(config(cfg)?).wait().map_err(zerr)
}

pub fn key(prefix: &str, suffix: &str) -> String {
    format!("{prefix}/{suffix}")
}

/// Declare the two input subscribers; keep the returned handles alive.
pub fn subscribe_inputs(session: &Session, prefix: &str, shared: Arc<Shared>) -> Result<Vec<Subscriber<()>>> {
    let mut subs = vec![];
    for (suffix, topic) in [("target/track", Topic::TargetTrack), ("lidar/points", Topic::Lidar)] {
        let sh = shared.clone();
        let sub = session
            .declare_subscriber(key(prefix, suffix))
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                let now = sh.clock.now();
                let outcome = {
                    let mut inp = lock(&sh.inputs);
                    match topic {
                        Topic::TargetTrack => inp.ingest_track(&bytes, now),
                        _ => inp.ingest_cloud(&bytes, now),
                    }
                };
                match outcome {
                    Ingest::Accepted => sh.log.log(topic, now, now, bytes.into_owned()),
                    Ingest::Rejected { reason, log } => {
                        if log {
                            eprintln!("companion: rejected {} on {}: {} (further ones this burst only counted)", bytes.len(), suffix, reason.as_str());
                            sh.log.log_json(Topic::Events, now, &serde_json::json!({"stamp": now, "event": "rejected", "key": suffix, "reason": reason.as_str(), "bytes": bytes.len()}));
                        }
                    }
                }
            })
            .wait()
            .map_err(zerr)?;
        subs.push(sub);
    }
    Ok(subs)
}

/// Fire-and-forget put (monitoring must never stall a loop).
pub fn put(session: &Session, key: &str, bytes: Vec<u8>) {
    if let Err(e) = session.put(key, bytes).wait() {
        eprintln!("companion: zenoh put {key}: {e}");
    }
}
