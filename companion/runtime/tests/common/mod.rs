//! Scaffolding the runtime's loopback tests share: free ports, the companion's config for a test,
//! the embedded mission, and a Zenoh peer session that publishes the companion's inputs.
#![allow(dead_code)] // each test binary uses its own part
use fafp_types::protocol::ReplanSetup;
use fafp_runtime::config::{CompanionConfig, Overrides};
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use zenoh::Wait;

/// MAVLink UDP port and Zenoh TCP port, free on 127.0.0.1.
pub fn free_ports() -> (u16, u16) {
    let udp = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let tcp = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    (udp, tcp)
}

pub fn unix() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64()
}

/// The vehicle of mission_configs/id_forest_medium.toml: 4 m/s, 5 m/s², altitudes 1–6 m, following at 2.5 m.
pub fn setup() -> ReplanSetup {
    ReplanSetup::for_flight(4.0, 5.0, [1.0, 6.0], 2.5).unwrap()
}

/// The default config on loopback: MAVLink `udpin` on `mav`, Zenoh listening on `zport`, key
/// prefix `prefix`, planner `planner`, arming on (as the demo and the harness fly).
pub fn loopback_config(mav: u16, zport: u16, prefix: &str, planner: &str) -> CompanionConfig {
    CompanionConfig::default()
        .apply(Overrides {
            mavlink_url: Some(format!("udpin:127.0.0.1:{mav}")),
            zenoh_listen: vec![format!("tcp/127.0.0.1:{zport}")],
            prefix: Some(prefix.into()),
            planner: Some(planner.into()),
            arm: Some(true),
            ..Default::default()
        })
        .unwrap()
}

/// A Zenoh peer connected to the companion's listener only (no multicast scouting), given time to
/// join before the first publication.
pub fn input_session(zport: u16) -> zenoh::Session {
    let mut zc = zenoh::Config::default();
    zc.insert_json5("mode", r#""peer""#).unwrap();
    zc.insert_json5("scouting/multicast/enabled", "false").unwrap();
    zc.insert_json5("connect/endpoints", &format!(r#"["tcp/127.0.0.1:{zport}"]"#)).unwrap();
    let z = zenoh::open(zc).wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    z
}
