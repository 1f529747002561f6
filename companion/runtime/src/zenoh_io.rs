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
use crate::config::{AccessControlCfg, ZenohCfg};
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

/// JSON text of a string or list of strings (cannot fail).
fn js<T: serde::Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).expect("strings serialise")
}

/// The keys a remote monitor may subscribe to (and nothing else) under access control.
pub const MONITOR_SUFFIXES: [&str; 3] = ["status", "plan", "setpoint"];

/// Zenoh config from ours: optional base file, mode, endpoints, multicast scouting, TLS files,
/// access control.
pub fn config(cfg: &ZenohCfg) -> Result<Config> {
    let mut c = if cfg.config_file.is_empty() {
        Config::default()
    } else {
        Config::from_file(&cfg.config_file).map_err(|e| zerr(format!("zenoh.config_file {}: {e}", cfg.config_file)))?
    };
    let set = |c: &mut Config, k: &str, v: String| c.insert_json5(k, &v).map_err(|e| zerr(format!("{k}: {e}")));
    set(&mut c, "mode", js(&cfg.mode))?;
    set(&mut c, "scouting/multicast/enabled", cfg.multicast_scouting.to_string())?;
    set(&mut c, "connect/retry", reconnect_json5(cfg.reconnect_init_ms, cfg.reconnect_max_ms))?;
    if !cfg.connect.is_empty() {
        set(&mut c, "connect/endpoints", js(&cfg.connect))?;
    }
    if !cfg.listen.is_empty() {
        set(&mut c, "listen/endpoints", js(&cfg.listen))?;
    }
    let t = &cfg.tls;
    for (k, v) in [("listen_certificate", &t.listen_certificate), ("listen_private_key", &t.listen_private_key), ("root_ca_certificate", &t.root_ca_certificate)] {
        if !v.is_empty() {
            set(&mut c, &format!("transport/link/tls/{k}"), js(v))?;
        }
    }
    if t.enable_mtls {
        set(&mut c, "transport/link/tls/enable_mtls", "true".into())?;
    }
    if cfg.access_control.enabled {
        set(&mut c, "access_control", access_control(&cfg.access_control, &cfg.prefix).to_string())?;
        // Gossip would hand a remote session the locators of the other peers (e.g. the sensors).
        set(&mut c, "scouting/gossip/enabled", "false".into())?;
    }
    Ok(c)
}

/// Zenoh `connect/retry` (how soon a lost `connect` endpoint is tried again), JSON5.
pub fn reconnect_json5(init_ms: u64, max_ms: u64) -> String {
    format!("{{period_init_ms: {init_ms}, period_max_ms: {max_ms}, period_increase_factor: 2.0}}")
}

/// The Zenoh `access_control` section for `[zenoh.access_control]`: default deny; trusted links
/// (interface × protocol) may do everything on every key; every session (the wildcard subject)
/// may declare subscribers on, and receive puts of, `<prefix>/{status,plan,setpoint}` only.
/// Zenoh grants a message when any subject of the link allows it, so trusted links keep full
/// access while the rest is read-only.
pub fn access_control(acl: &AccessControlCfg, prefix: &str) -> serde_json::Value {
    let monitor_keys: Vec<String> = MONITOR_SUFFIXES.iter().map(|s| key(prefix, s)).collect();
    let all = ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply", "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"];
    let mut trusted = serde_json::json!({"id": "trusted"});
    if !acl.trusted_interfaces.is_empty() {
        trusted["interfaces"] = serde_json::json!(acl.trusted_interfaces);
    }
    if !acl.trusted_protocols.is_empty() {
        trusted["link_protocols"] = serde_json::json!(acl.trusted_protocols);
    }
    serde_json::json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": [
            {"id": "trusted_all", "messages": all, "flows": ["ingress", "egress"], "key_exprs": ["**"], "permission": "allow"},
            {"id": "monitor_subscribe", "messages": ["declare_subscriber"], "flows": ["ingress"], "key_exprs": monitor_keys, "permission": "allow"},
            {"id": "monitor_receive", "messages": ["put"], "flows": ["egress"], "key_exprs": monitor_keys, "permission": "allow"},
        ],
        "subjects": [trusted, {"id": "everyone"}],
        "policies": [
            {"id": "trusted_links", "rules": ["trusted_all"], "subjects": ["trusted"]},
            {"id": "read_only_monitoring", "rules": ["monitor_subscribe", "monitor_receive"], "subjects": ["everyone"]},
        ],
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    fn acl_of(c: &Config) -> Value {
        serde_json::from_str(&c.get_json("access_control").unwrap()).unwrap()
    }

    #[test]
    fn access_control_is_accepted_by_zenoh() {
        let mut cfg = ZenohCfg::default();
        cfg.access_control.enabled = true;
        let c = config(&cfg).expect("zenoh accepts the generated access_control");
        let acl = acl_of(&c);
        assert_eq!(acl["enabled"], true);
        assert_eq!(acl["default_permission"], "deny");
        assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "false");
        assert!(acl.to_string().contains("fafp/uav0/status"));
    }

    #[test]
    fn reconnect_retry_is_set() {
        let c = config(&ZenohCfg::default()).expect("zenoh accepts connect/retry");
        let r: Value = serde_json::from_str(&c.get_json("connect/retry").unwrap()).unwrap();
        assert_eq!(r["period_init_ms"], 250);
        assert_eq!(r["period_max_ms"], 500);
    }

    #[test]
    fn shipped_router_config_has_the_companion_acl() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../mission_configs/zenoh_router.json5");
        let router = Config::from_file(path).expect("mission_configs/zenoh_router.json5 parses");
        let mut cfg = ZenohCfg::default();
        cfg.access_control.enabled = true;
        assert_eq!(acl_of(&router), acl_of(&config(&cfg).unwrap()), "zenoh_router.json5 ACL = the companion's for fafp/uav0");
    }
}
