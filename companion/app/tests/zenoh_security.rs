//! Zenoh link security of `companion run` (docs/RELIABILITY.md, "Security"):
//! - access control: with `[zenoh.access_control] enabled`, a session on an untrusted link (here:
//!   TLS) may subscribe to `<prefix>/status` but its puts — fake tracks, clouds, status, setpoint,
//!   commands — never arrive, while a trusted local sensor (TCP on loopback) still feeds the
//!   companion;
//! - TLS: a throwaway CA and server certificate are generated here (rcgen; nothing is committed); a
//!   client that trusts the CA connects and receives status, one with another CA (or none) or
//!   plain TCP cannot connect.
//! Loopback only, ~15 s for both.
mod common;
use common::*;
use rcgen::{BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair, KeyUsagePurpose};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

struct Pki {
    ca: PathBuf,
    rogue_ca: PathBuf,
    cert: PathBuf,
    key: PathBuf,
}

fn ca(name: &str) -> (String, Issuer<'static, KeyPair>) {
    let mut p = CertificateParams::new(Vec::<String>::new()).unwrap();
    p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    p.distinguished_name.push(DnType::CommonName, name);
    p.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign, KeyUsagePurpose::DigitalSignature];
    let key = KeyPair::generate().unwrap();
    let pem = p.self_signed(&key).unwrap().pem();
    (pem, Issuer::new(p, key))
}

/// CA, server certificate for 127.0.0.1 + localhost signed by it, and an unrelated CA, in `dir`.
fn pki(dir: &Path) -> Pki {
    let (ca_pem, issuer) = ca("fafp test CA");
    let (rogue_pem, _) = ca("some other CA");
    let mut p = CertificateParams::new(vec!["127.0.0.1".to_string(), "localhost".to_string()]).unwrap();
    p.distinguished_name.push(DnType::CommonName, "fafp-companion");
    p.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth];
    let key = KeyPair::generate().unwrap();
    let cert = p.signed_by(&key, &issuer).unwrap();
    let w = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    Pki { ca: w("ca.pem", ca_pem), rogue_ca: w("rogue_ca.pem", rogue_pem), cert: w("server.pem", cert.pem()), key: w("server.key", key.serialize_pem()) }
}

fn write_config(dir: &Path, pki: &Pki, listen: &[String], acl: bool) -> String {
    let path = dir.join("companion.toml");
    let list = listen.iter().map(|e| format!("{e:?}")).collect::<Vec<_>>().join(", ");
    let text = format!(
        "[zenoh]\nlisten = [{list}]\n[zenoh.access_control]\nenabled = {acl}\n[zenoh.tls]\nlisten_certificate = {:?}\nlisten_private_key = {:?}\n",
        pki.cert.to_str().unwrap(),
        pki.key.to_str().unwrap()
    );
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

fn ca_setting(ca: &Path) -> Vec<(&'static str, String)> {
    vec![("transport/link/tls/root_ca_certificate", format!("{:?}", ca.to_str().unwrap()))]
}

/// A client session to `endpoint`, retried while the companion starts.
fn client_when_up(endpoint: &str, extra: &[(&str, String)]) -> zenoh::Session {
    let t0 = Instant::now();
    loop {
        match session("client", endpoint, extra) {
            Ok(s) => return s,
            Err(e) => {
                assert!(t0.elapsed() < Duration::from_secs(20), "never connected to {endpoint}: {e}");
                std::thread::sleep(Duration::from_millis(200));
            }
        }
    }
}

/// Every JSON status received, newest last.
fn collect_status(z: &zenoh::Session, prefix: &str) -> (zenoh::pubsub::Subscriber<()>, Arc<Mutex<Vec<Value>>>) {
    let got = Arc::new(Mutex::new(vec![]));
    let g = got.clone();
    let sub = z
        .declare_subscriber(format!("{prefix}/status"))
        .callback(move |s| {
            if let Ok(v) = serde_json::from_slice::<Value>(&s.payload().to_bytes()) {
                g.lock().unwrap().push(v);
            }
        })
        .wait()
        .unwrap();
    (sub, got)
}

/// The newest status received after now + `after` (waits for it).
fn next_status(got: &Arc<Mutex<Vec<Value>>>, after: Duration) -> Value {
    std::thread::sleep(after);
    let n = got.lock().unwrap().len();
    let t0 = Instant::now();
    loop {
        if let Some(v) = got.lock().unwrap().get(n) {
            return v.clone();
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "no status after {n}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn counter(st: &Value, k: &str) -> u64 {
    st["counters"][k].as_u64().unwrap_or_else(|| panic!("counters.{k} in {st}"))
}

#[test]
fn acl_remote_sessions_are_read_only() {
    let dir = temp_dir("acl");
    let pki = pki(&dir);
    let (mav, tcp, tls) = (free_udp(), free_tcp(), free_tcp());
    let (tcp_ep, tls_ep) = (format!("tcp/127.0.0.1:{tcp}"), format!("tls/127.0.0.1:{tls}"));
    let config = write_config(&dir, &pki, &[tcp_ep.clone(), tls_ep.clone()], true);
    let prefix = "test/acl";
    let mut child = KillOnDrop(Some(spawn_companion(mav, &args(&["--config", &config, "--prefix", prefix]))));

    // The remote monitor: a TLS client, i.e. not a trusted link (trusted = TCP on `lo`).
    let remote = client_when_up(&tls_ep, &ca_setting(&pki.ca));
    let (_rs, statuses) = collect_status(&remote, prefix);
    let leaked = Arc::new(Mutex::new(0u64));
    let l2 = leaked.clone();
    let _rt = remote.declare_subscriber(format!("{prefix}/target/track")).callback(move |_| *l2.lock().unwrap() += 1).wait().unwrap();
    // A trusted local sensor driver, watching everything under the prefix.
    let local = peer_session(tcp);
    let seen: Arc<Mutex<Vec<(String, Vec<u8>)>>> = Arc::new(Mutex::new(vec![]));
    let s2 = seen.clone();
    let _ls = local
        .declare_subscriber(format!("{prefix}/**"))
        .callback(move |s| s2.lock().unwrap().push((s.key_expr().to_string(), s.payload().to_bytes().into_owned())))
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));

    // 1. The remote session tries to steer the vehicle: valid tracks and clouds, a fake status and
    //    setpoint, a command key. None of it may arrive anywhere.
    for k in 0..10u64 {
        put_inputs(&remote, prefix, k);
        remote.put(format!("{prefix}/status"), r#"{"spoofed": true}"#).wait().unwrap();
        remote.put(format!("{prefix}/setpoint"), r#"{"spoofed": true}"#).wait().unwrap();
        remote.put(format!("{prefix}/command/arm"), "spoofed").wait().unwrap();
        remote.delete(format!("{prefix}/target/track")).wait().unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    let st = next_status(&statuses, Duration::from_millis(700));
    assert_eq!((counter(&st, "tracks"), counter(&st, "clouds"), counter(&st, "rejected")), (0, 0, 0), "remote inputs reached the companion: {st}");
    assert!(statuses.lock().unwrap().len() >= 2, "the remote session receives status");
    // (The remote's own status subscriber does see its fake status: Zenoh delivers a put to the
    // subscribers of the same session. What matters is that no other session does.)
    let spoofed = seen.lock().unwrap().iter().filter(|(k, v)| k.contains("command") || String::from_utf8_lossy(v).contains("spoofed") || k.ends_with("target/track")).count();
    assert_eq!(spoofed, 0, "remote puts reached a local session");

    // 2. The trusted local sensor still feeds the companion, and its inputs are not forwarded to
    //    the untrusted session (whose track subscriber has so far seen only its own 10 puts and 10
    //    deletes, delivered inside its session).
    let own = *leaked.lock().unwrap();
    assert_eq!(own, 20);
    let n = publish_for(&local, prefix, 1.0);
    let st = next_status(&statuses, Duration::from_millis(300));
    assert_eq!((counter(&st, "tracks"), counter(&st, "clouds")), (n, n), "local inputs accepted: {st}");
    assert_eq!(*leaked.lock().unwrap(), own, "inputs were forwarded to the untrusted session");
    eprintln!("ACL: remote received {} status, 0 of its 10 tracks / 10 clouds / 30 other puts arrived; local {n} tracks accepted", statuses.lock().unwrap().len());

    drop((remote, local));
    stop(child.take());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn tls_link_needs_the_right_ca() {
    let dir = temp_dir("tls");
    let pki = pki(&dir);
    let (mav, tls) = (free_udp(), free_tcp());
    let tls_ep = format!("tls/127.0.0.1:{tls}");
    let config = write_config(&dir, &pki, std::slice::from_ref(&tls_ep), false);
    let prefix = "test/tls";
    let mut child = KillOnDrop(Some(spawn_companion(mav, &args(&["--config", &config, "--prefix", prefix]))));

    // The right CA: connects, receives status, and (no ACL here) its inputs count — the control
    // experiment of the ACL test above.
    let good = client_when_up(&tls_ep, &ca_setting(&pki.ca));
    let (_s, statuses) = collect_status(&good, prefix);
    std::thread::sleep(Duration::from_millis(300));
    let n = publish_for(&good, prefix, 0.6);
    let st = next_status(&statuses, Duration::from_millis(300));
    assert_eq!(counter(&st, "tracks"), n, "{st}");
    // The certificate also names `localhost`.
    let by_name = session("client", &format!("tls/localhost:{tls}"), &ca_setting(&pki.ca));
    assert!(by_name.is_ok(), "tls/localhost: {:?}", by_name.err());

    // Another CA, no CA (system roots) and plain TCP on the TLS port: no session.
    let t0 = Instant::now();
    let rogue = session("client", &tls_ep, &ca_setting(&pki.rogue_ca));
    assert!(rogue.is_err(), "a client trusting another CA connected");
    assert!(session("client", &tls_ep, &[]).is_err(), "a client without the CA connected");
    assert!(session("client", &format!("tcp/127.0.0.1:{tls}"), &[]).is_err(), "plain TCP to the TLS port connected");
    eprintln!("TLS: good CA ok, {n} tracks accepted; three refused connections took {:.2} s", t0.elapsed().as_secs_f64());

    // `companion monitor` over TLS: the CA works, another CA exits 1.
    let mon = |ca: &Path| Command::new(bin()).args(["monitor", "--connect", &tls_ep, "--prefix", prefix, "--tls-ca", ca.to_str().unwrap(), "--once", "--json", "--wait", "5"]).output().unwrap();
    let ok = mon(&pki.ca);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let v: Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert!(v["status"]["phase"].is_string(), "{v}");
    let bad = mon(&pki.rogue_ca);
    assert_eq!(bad.status.code(), Some(1));

    drop((good, by_name));
    stop(child.take());
    let _ = std::fs::remove_dir_all(&dir);
}
