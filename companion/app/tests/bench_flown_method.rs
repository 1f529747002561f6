//! The plan shaping is part of the method: `companion bench` on the method file that
//! `companion method --flown` writes (mission_configs/methods/ours_flown.toml) gives the same rows
//! as `ours` with `--as-flown` (companion run's [planning]), and different rows from `ours` as sampled.
mod common;
use common::*;
use std::process::Command;

/// episodes.csv without the method name and the wall time (Time).
fn rows(dir: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let skip = [head.iter().position(|h| *h == "method").unwrap(), head.iter().position(|h| *h == "Time").unwrap()];
    lines.map(|l| l.split(',').enumerate().filter(|(i, _)| !skip.contains(i)).map(|(_, v)| v).collect::<Vec<_>>().join(",")).collect()
}

fn bench(out: &std::path::Path, extra: &[&str]) -> Vec<String> {
    let root = root();
    let o = Command::new(bin())
        .args(["bench", "--mission", &format!("{root}/mission_configs/id_forest_medium.toml"), "--episodes-per-group", "2", "--resamples", "10", "--threads", "1"])
        .args(["--out", out.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    rows(out)
}

#[test]
fn the_flown_method_file_benches_as_flown() {
    let dir = temp_dir("bench-flown");
    let file = format!("{}/mission_configs/methods/ours_flown.toml", root());
    let as_flown = bench(&dir.join("as_flown"), &["--methods", "ours", "--as-flown"]);
    let from_file = bench(&dir.join("file"), &["--methods", &file]);
    let sampled = bench(&dir.join("sampled"), &["--methods", "ours"]);
    assert_eq!(as_flown.len(), 2);
    assert_eq!(from_file, as_flown);
    assert_ne!(sampled, as_flown, "the shaping changes what is executed");
    let _ = std::fs::remove_dir_all(&dir);
}
