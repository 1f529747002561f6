//! `companion train planner` on a few scenes of real expert data: `max_steps` stops the run after
//! exactly that many optimiser steps, and resuming a finished run is a no-op (no extra step, epoch
//! or validation), so a script can re-run a stage without changing its result.
mod common;
use std::process::Command;

fn state(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("state.json")).expect("state.json written");
    serde_json::from_str(&text).expect("state.json parses")
}

#[test]
fn step_budget_is_exact_and_a_finished_run_resumes_as_a_no_op() {
    let d = common::temp_dir("train-budget");
    let data = d.join("expert");
    let st = Command::new(common::bin())
        .args(["data", "--out", data.to_str().unwrap(), "--scenes", "10", "--planners", "rrtconnect", "--replans", "3", "--threads", "1"])
        .output()
        .unwrap();
    assert!(st.status.success(), "data: {}", String::from_utf8_lossy(&st.stderr));
    let ckpt = d.join("ckpt");
    let cfg = d.join("train.json");
    let conf = serde_json::json!({
        "preset": "tiny", "variant": "base", "data": data, "out": d.join("w.safetensors"),
        "checkpoint_dir": ckpt, "batch_size": 4, "epochs": 50, "steps_per_epoch": 4,
        "max_steps": 6, "val_records": 8, "seed": 0
    });
    std::fs::write(&cfg, serde_json::to_string(&conf).unwrap()).unwrap();
    let train = || {
        let o = Command::new(common::bin())
            .args(["train", "planner", "--config", cfg.to_str().unwrap()])
            .env("RAYON_NUM_THREADS", "1")
            .output()
            .unwrap();
        assert!(o.status.success(), "train: {}", String::from_utf8_lossy(&o.stderr));
    };
    train();
    let first = state(&ckpt);
    assert_eq!(first["step"], 6, "stops after max_steps: {first}");
    assert_eq!(first["epoch"], 2, "4 + 2 steps = two epochs (the last partial): {first}");
    train();
    let again = state(&ckpt);
    assert_eq!(again["step"], first["step"]);
    assert_eq!(again["epoch"], first["epoch"]);
    assert_eq!(again["history"].as_array().map(|h| h.len()), Some(2));
    let _ = std::fs::remove_dir_all(&d);
}
