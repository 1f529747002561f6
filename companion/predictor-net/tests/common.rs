#![allow(dead_code)]
use std::path::PathBuf;

pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fafp-predictor-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}
