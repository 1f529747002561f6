//! CI for the fuzz targets without libFuzzer or an instrumented build (docs/RELIABILITY.md,
//! "CI: corpus replay + seeded mutation smoke"). For every target of `fafp_fuzz_checks::TARGETS`:
//! (a) every committed seed `companion/fuzz/corpus/<target>/*` and every past crash
//!     `companion/fuzz/artifacts/<target>/crash-*` (regression inputs) is replayed;
//! (b) a deterministic smoke run: `MUTANTS_PER_SEED` variants of each seed from `mutate::mutate`, with
//!     a SplitMix64 PRNG seeded with 0 (the same inputs on every run and machine).
//! The same check functions are what the cargo-fuzz targets call. A failure names the target, the
//! input (corpus/artifact file, or seed + mutation index), its length and first bytes in hex, and the
//! panic message; the failing inputs are written to `$CARGO_TARGET_TMPDIR/fuzz-smoke/<target>/` so they
//! can be copied to `companion/fuzz/artifacts/<target>/crash-…` and replayed with cargo-fuzz.
//! `FAFP_FUZZ_SMOKE_MUTANTS=N` overrides the number of variants per seed (a longer local run).
use fafp_fuzz_checks::mutate::{self, Rng};
use fafp_fuzz_checks::TARGETS;
use std::any::Any;
use std::cell::Cell;
use std::io::Write;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Once;
use std::time::Instant;

/// Whether the target's decoder accepts `d` (so the invariant checks behind it ran): reported as the
/// share of mutants that got past the first parsing gate, the strength of the smoke run.
fn accepted(target: &str, d: &[u8]) -> bool {
    use fafp_runtime::mavlink_link::{ingest_bytes, RxCounts};
    match target {
        "track_json" => fafp_runtime::codec::track::decode_track(d).is_ok(),
        "point_cloud" => fafp_runtime::codec::cloud::decode_cloud(d, 200_000).is_ok(),
        "mavlink_frames" => {
            let mut n = RxCounts::default();
            ingest_bytes(&mut Default::default(), d, None, 1.0, &mut n) > 0
        }
        "mavlink_message" => {
            use mavlink::{MavlinkVersion, Message};
            d.len() >= 6 && {
                let v = if d[0] & 0x80 != 0 { MavlinkVersion::V1 } else { MavlinkVersion::V2 };
                let raw = u32::from_le_bytes([d[1], d[2], d[3], 0]);
                let id = if d[0] & 0x40 != 0 { raw } else { fafp_fuzz_checks::MAVLINK_USED_IDS[(raw % 4) as usize] };
                mavlink::dialects::common::MavMessage::parse(v, id, &d[6..]).is_ok()
            }
        }
        "mission_toml" => std::str::from_utf8(d).is_ok_and(|t| fafp_bench::mission::Mission::from_toml(t).is_ok()),
        "runtime_config" => {
            fafp_runtime::config::parse_signing_key(d).is_ok()
                || std::str::from_utf8(d).is_ok_and(|t| fafp_runtime::config::CompanionConfig::from_toml(t).is_ok())
        }
        _ => false,
    }
}

const FUZZ_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz");

/// Variants per seed, per target: chosen so each target's run takes about 1–2 s in release on the
/// shared 2-core development machine (see the doc for the measured counts and times).
fn mutants_per_seed(target: &str) -> usize {
    if let Some(n) = std::env::var("FAFP_FUZZ_SMOKE_MUTANTS").ok().and_then(|s| s.parse().ok()) {
        return n;
    }
    match target {
        "track_json" => 175_000,
        "point_cloud" => 150_000,
        "mavlink_frames" => 40_000,
        "mavlink_message" => 250_000,
        "mission_toml" => 20_000,
        "runtime_config" => 10_000,
        other => panic!("no mutation budget for target {other}"),
    }
}

/// Stop generating variants after this many failures (the report is long enough by then).
const MAX_FAILURES: usize = 10;

thread_local! {
    /// Set while a check runs under `catch_unwind`: the panic hook stays quiet (the failure is
    /// reported once, with the input, by `replay`).
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

fn install_quiet_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                default(info);
            }
        }));
    });
}

fn panic_message(p: &(dyn Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-string panic payload)".into()
    }
}

fn hex_head(d: &[u8]) -> String {
    let head: String = d.iter().take(48).map(|b| format!("{b:02x}")).collect();
    if d.len() > 48 {
        format!("{head}…")
    } else {
        head
    }
}

/// The files of a directory, sorted by name (`None` if it does not exist).
fn files(dir: &Path, keep: impl Fn(&str) -> bool) -> Option<Vec<(String, Vec<u8>)>> {
    let rd = std::fs::read_dir(dir).ok()?;
    let mut v: Vec<(String, Vec<u8>)> = rd
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .filter(|p| keep(p.file_name().unwrap().to_str().unwrap()))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    Some(v)
}

struct Failure {
    label: String,
    input: Vec<u8>,
    message: String,
}

fn replay(target: &str) {
    install_quiet_hook();
    let check = TARGETS.iter().find(|(n, _)| *n == target).unwrap_or_else(|| panic!("unknown target {target}")).1;
    let fuzz = Path::new(FUZZ_DIR);
    let seeds = files(&fuzz.join("corpus").join(target), |_| true)
        .unwrap_or_else(|| panic!("{target}: no seed corpus companion/fuzz/corpus/{target}/"));
    assert!(!seeds.is_empty(), "{target}: empty seed corpus companion/fuzz/corpus/{target}/");
    // Only crash-* are committed (companion/fuzz/.gitignore); other artifacts (timeouts, OOMs of a
    // local run) are skipped.
    let artifacts = files(&fuzz.join("artifacts").join(target), |n| n.starts_with("crash-")).unwrap_or_default();

    let mut failures: Vec<Failure> = Vec::new();
    let run = |label: &dyn Fn() -> String, input: &[u8], failures: &mut Vec<Failure>| {
        QUIET.with(|q| q.set(true));
        let r = panic::catch_unwind(AssertUnwindSafe(|| check(input)));
        QUIET.with(|q| q.set(false));
        if let Err(p) = r {
            failures.push(Failure { label: label(), input: input.to_vec(), message: panic_message(&*p) });
        }
    };

    let t0 = Instant::now();
    for (name, data) in &seeds {
        run(&|| format!("corpus/{target}/{name}"), data, &mut failures);
    }
    for (name, data) in &artifacts {
        run(&|| format!("artifacts/{target}/{name}"), data, &mut failures);
    }
    let t_replay = t0.elapsed();

    let per_seed = mutants_per_seed(target);
    let layout = mutate::layout(target);
    let seed_bytes: Vec<Vec<u8>> = seeds.iter().map(|(_, d)| d.clone()).collect();
    let mut rng = Rng::new(0);
    let mut mutants = 0usize;
    let mut total_len = 0usize;
    let mut n_accepted = 0usize;
    let t1 = Instant::now();
    'seeds: for (si, (name, seed)) in seeds.iter().enumerate() {
        for j in 0..per_seed {
            let m = mutate::mutate(&mut rng, layout, seed, &seed_bytes);
            total_len += m.len();
            mutants += 1;
            n_accepted += accepted(target, &m) as usize;
            run(&|| format!("mutation #{} (seed corpus/{target}/{name}, variant {j})", si * per_seed + j), &m, &mut failures);
            if failures.len() >= MAX_FAILURES {
                break 'seeds;
            }
        }
    }
    let t_mut = t1.elapsed();

    let execs = seeds.len() + artifacts.len() + mutants;
    let line = format!(
        "fuzz-smoke {target}: {execs} executions ({} seeds + {} crash artifacts replayed in {:.3} s, \
         {mutants} mutants of mean {} bytes in {:.2} s, {:.0} exec/s, {:.1} % accepted by the decoder), \
         {} failures\n",
        seeds.len(),
        artifacts.len(),
        t_replay.as_secs_f64(),
        total_len / mutants.max(1),
        t_mut.as_secs_f64(),
        mutants as f64 / t_mut.as_secs_f64().max(1e-9),
        100.0 * n_accepted as f64 / mutants.max(1) as f64,
        failures.len(),
    );
    // Straight to stderr, past the test harness's output capture: CI logs show the counts of passing runs.
    let _ = std::io::stderr().write_all(line.as_bytes());

    if !failures.is_empty() {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-smoke").join(target);
        let _ = std::fs::create_dir_all(&dir);
        let mut report = format!("fuzz target {target}: {} failing input(s)\n", failures.len());
        for (k, f) in failures.iter().enumerate() {
            let saved = dir.join(format!("failure-{k}"));
            let _ = std::fs::write(&saved, &f.input);
            report += &format!(
                "  [{target}] {}: {}\n    input {} bytes: {}\n    saved as {}\n",
                f.label,
                f.message,
                f.input.len(),
                hex_head(&f.input),
                saved.display()
            );
        }
        report += &format!(
            "  reproduce: copy the file to companion/fuzz/artifacts/{target}/crash-<name> (replayed here) and \
             `cargo +nightly fuzz run --fuzz-dir companion/fuzz {target} <file>`"
        );
        panic!("{report}");
    }
}

#[test]
fn track_json() {
    replay("track_json");
}

#[test]
fn point_cloud() {
    replay("point_cloud");
}

#[test]
fn mavlink_frames() {
    replay("mavlink_frames");
}

#[test]
fn mavlink_message() {
    replay("mavlink_message");
}

#[test]
fn mission_toml() {
    replay("mission_toml");
}

#[test]
fn runtime_config() {
    replay("runtime_config");
}

/// Every target has its seeds and a cargo-fuzz target that is a one-liner over this crate's function,
/// so the fuzzer and this test check the same thing.
#[test]
fn every_cargo_fuzz_target_calls_the_shared_check() {
    let fuzz = Path::new(FUZZ_DIR);
    let manifest = std::fs::read_to_string(fuzz.join("Cargo.toml")).unwrap();
    for (name, _) in TARGETS {
        assert!(fuzz.join("corpus").join(name).is_dir(), "no companion/fuzz/corpus/{name}/");
        let src = std::fs::read_to_string(fuzz.join("fuzz_targets").join(format!("{name}.rs")))
            .unwrap_or_else(|e| panic!("companion/fuzz/fuzz_targets/{name}.rs: {e}"));
        assert!(src.contains(&format!("fafp_fuzz_checks::{name}(")), "fuzz_targets/{name}.rs does not call fafp_fuzz_checks::{name}");
        assert!(manifest.contains(&format!("name = \"{name}\"")), "companion/fuzz/Cargo.toml has no [[bin]] {name}");
    }
    let n_targets = std::fs::read_dir(fuzz.join("fuzz_targets")).unwrap().count();
    assert_eq!(n_targets, TARGETS.len(), "a fuzz target without an entry in fafp_fuzz_checks::TARGETS");
}
