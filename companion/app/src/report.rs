//! Benchmark aggregation and output: summary.json (split → method → group → metric, `macro`, `ci`),
//! tables.md (the paper's tables), episodes.csv (one row per episode × method), meta.json.
use anyhow::Result;
use fafp_bench::metrics::{mean, stratified_bootstrap, EpisodeMetrics, Interval, CI_KEYS, KEYS};
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

#[derive(Clone, Debug)]
pub struct EpisodeRow {
    pub split: String,
    pub group: String,
    pub episode: usize,
    pub candidate: usize,
    pub method: String,
    pub metrics: EpisodeMetrics,
    pub collided: bool,
    pub planner_failures: usize,
    pub first_failure: Option<String>,
}

/// Aggregates of one (split, method).
pub struct MethodSummary {
    pub groups: BTreeMap<String, BTreeMap<&'static str, f64>>,
    pub macro_: BTreeMap<&'static str, f64>,
    pub ci_groups: BTreeMap<String, BTreeMap<&'static str, Interval>>,
    pub ci_macro: BTreeMap<&'static str, Interval>,
    /// Fraction of episodes with any collision, per group.
    pub collided: BTreeMap<String, f64>,
    pub failures: BTreeMap<String, usize>,
}

pub struct Report {
    /// split → (method order, method → summary); groups keep the order they were run in.
    pub splits: BTreeMap<String, Vec<(String, MethodSummary)>>,
    pub group_order: Vec<String>,
    pub skips: Vec<(String, usize, usize)>,
}

impl Report {
    pub fn build(rows: &[EpisodeRow], methods: &[String], skips: &[(String, usize, usize)], resamples: usize) -> Report {
        let group_order: Vec<String> = skips.iter().map(|s| s.0.clone()).collect();
        let mut splits: BTreeMap<String, Vec<(String, MethodSummary)>> = BTreeMap::new();
        let split_names: Vec<String> = {
            let mut s: Vec<String> = rows.iter().map(|r| r.split.clone()).collect();
            s.sort();
            s.dedup();
            s
        };
        for split in split_names {
            for method in methods {
                let sel: Vec<&EpisodeRow> = rows.iter().filter(|r| r.split == split && &r.method == method).collect();
                let groups: Vec<&String> = group_order.iter().filter(|g| sel.iter().any(|r| &r.group == *g)).collect();
                let mut ms = MethodSummary {
                    groups: BTreeMap::new(),
                    macro_: BTreeMap::new(),
                    ci_groups: BTreeMap::new(),
                    ci_macro: BTreeMap::new(),
                    collided: BTreeMap::new(),
                    failures: BTreeMap::new(),
                };
                for g in &groups {
                    let gr: Vec<&&EpisodeRow> = sel.iter().filter(|r| &r.group == *g).collect();
                    let mut m = BTreeMap::new();
                    for k in KEYS {
                        m.insert(k, mean(&gr.iter().map(|r| r.metrics.get(k)).collect::<Vec<_>>()));
                    }
                    ms.groups.insert((*g).clone(), m);
                    ms.collided.insert((*g).clone(), gr.iter().filter(|r| r.collided).count() as f64 / gr.len() as f64);
                    ms.failures.insert((*g).clone(), gr.iter().filter(|r| r.planner_failures > 0).count());
                }
                for k in KEYS {
                    ms.macro_.insert(k, mean(&groups.iter().map(|g| ms.groups[*g][k]).collect::<Vec<_>>()));
                }
                for (i, k) in CI_KEYS.iter().enumerate() {
                    let per_group: Vec<Vec<f64>> = groups.iter().map(|g| sel.iter().filter(|r| &r.group == *g).map(|r| r.metrics.get(k)).collect()).collect();
                    ms.ci_macro.insert(k, stratified_bootstrap(&per_group, resamples, i as u64));
                    for (g, v) in groups.iter().zip(&per_group) {
                        ms.ci_groups.entry((*g).clone()).or_default().insert(k, stratified_bootstrap(std::slice::from_ref(v), resamples, i as u64));
                    }
                }
                splits.entry(split.clone()).or_default().push((method.clone(), ms));
            }
        }
        Report { splits, group_order, skips: skips.to_vec() }
    }

    pub fn summary_json(&self) -> Value {
        let iv = |i: &Interval| json!({"mean": i.mean, "se": i.se, "lo": i.lo, "hi": i.hi});
        let mut top = Map::new();
        for (split, methods) in &self.splits {
            let mut sm = Map::new();
            for (method, s) in methods {
                let mut mm = Map::new();
                for (g, vals) in &s.groups {
                    mm.insert(g.clone(), json!(vals));
                }
                mm.insert("macro".into(), json!(s.macro_));
                let mut ci = Map::new();
                ci.insert("macro".into(), Value::Object(s.ci_macro.iter().map(|(k, v)| (k.to_string(), iv(v))).collect()));
                for (g, c) in &s.ci_groups {
                    ci.insert(g.clone(), Value::Object(c.iter().map(|(k, v)| (k.to_string(), iv(v))).collect()));
                }
                mm.insert("ci".into(), Value::Object(ci));
                sm.insert(method.clone(), Value::Object(mm));
            }
            top.insert(split.clone(), Value::Object(sm));
        }
        Value::Object(top)
    }

    fn metric_table(out: &mut String, title: &str, rows: &[(String, &BTreeMap<&'static str, f64>)]) {
        let _ = writeln!(out, "#### {title}\n");
        let _ = writeln!(out, "| Method | ADE↓ | FDE↓ | CR↓ | Smooth.↓ | STT@8↑ | STR@8↑ | Time (s)↓ |");
        let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
        for (name, m) in rows {
            let _ = writeln!(
                out,
                "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.4} |",
                m["ADE"], m["FDE"], m["CR"], m["Smooth"], m["STT@8"], m["STR@8"], m["Time"]
            );
        }
        out.push('\n');
    }

    pub fn markdown(&self) -> String {
        let mut out = String::new();
        for (split, methods) in &self.splits {
            let _ = writeln!(out, "### {} — macro average over groups\n", split.to_uppercase());
            let rows: Vec<(String, &BTreeMap<&str, f64>)> = methods.iter().map(|(n, s)| (n.clone(), &s.macro_)).collect();
            Self::metric_table(&mut out, &format!("{} macro", split.to_uppercase()), &rows);
            for g in &self.group_order {
                let rows: Vec<(String, &BTreeMap<&str, f64>)> = methods.iter().filter_map(|(n, s)| s.groups.get(g).map(|m| (n.clone(), m))).collect();
                if !rows.is_empty() {
                    Self::metric_table(&mut out, g, &rows);
                }
            }
            let _ = writeln!(out, "#### {} bootstrap (macro, stratified by group, mean (SE) [95% CI])\n", split.to_uppercase());
            let _ = writeln!(out, "| Method | FDE | CR | STT@8 | STR@8 |\n|---|---|---|---|---|");
            for (n, s) in methods {
                let c = |k: &str| {
                    let i = s.ci_macro[k];
                    format!("{:.3} ({:.3}) [{:.3}, {:.3}]", i.mean, i.se, i.lo, i.hi)
                };
                let _ = writeln!(out, "| {n} | {} | {} | {} | {} |", c("FDE"), c("CR"), c("STT@8"), c("STR@8"));
            }
            let _ = writeln!(out, "\n#### {} episode-level collision fraction (episodes with any collision)\n", split.to_uppercase());
            let groups: Vec<&String> = self.group_order.iter().filter(|g| methods.iter().any(|(_, s)| s.groups.contains_key(*g))).collect();
            let _ = writeln!(out, "| Method | {} |", groups.iter().map(|g| g.as_str()).collect::<Vec<_>>().join(" | "));
            let _ = writeln!(out, "|---|{}", "---|".repeat(groups.len()));
            for (n, s) in methods {
                let _ = writeln!(out, "| {n} | {} |", groups.iter().map(|g| format!("{:.2}", s.collided[*g])).collect::<Vec<_>>().join(" | "));
            }
            out.push('\n');
        }
        let _ = writeln!(out, "#### Episodes per group (effective / skipped target-path candidates)\n");
        let _ = writeln!(out, "| Group | Episodes | Skipped |\n|---|---|---|");
        for (g, n, s) in &self.skips {
            let _ = writeln!(out, "| {g} | {n} | {s} |");
        }
        out
    }

    pub fn write(&self, dir: &Path, rows: &[EpisodeRow], wall: f64, command: &str, future_bias: f32, skip_reasons: &[(String, usize, String)]) -> Result<()> {
        std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&self.summary_json())?)?;
        std::fs::write(dir.join("tables.md"), self.markdown())?;
        let mut csv = String::from("split,group,episode,candidate,method,ADE,FDE,CR,Smooth,STT@8,STR@8,Time,collided,planner_failures\n");
        for r in rows {
            let m = &r.metrics;
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{}",
                r.split, r.group, r.episode, r.candidate, r.method, m.ade, m.fde, m.cr, m.smooth, m.stt, m.str_, m.time, r.collided as u8, r.planner_failures
            );
        }
        std::fs::write(dir.join("episodes.csv"), csv)?;
        let failures: Vec<Value> = rows.iter().filter_map(|r| r.first_failure.as_ref().map(|f| json!({"group": r.group, "episode": r.episode, "method": r.method, "failure": f}))).collect();
        let meta = json!({
            "command": command,
            "wall_seconds": wall,
            "threads": rayon::current_num_threads(),
            "future_bias": future_bias,
            "groups": self.skips.iter().map(|(g, n, s)| json!({"group": g, "episodes": n, "skipped": s})).collect::<Vec<_>>(),
            "episode_collision_fraction": self.splits.iter().map(|(sp, ms)| (sp.clone(), ms.iter().map(|(n, s)| (n.clone(), json!(s.collided))).collect::<Map<_, _>>().into())).collect::<Map<String, Value>>(),
            "planner_failures": failures,
            "skipped_candidates": skip_reasons.iter().map(|(g, c, r)| json!({"group": g, "candidate": c, "reason": r})).collect::<Vec<_>>(),
        });
        std::fs::write(dir.join("meta.json"), serde_json::to_string_pretty(&meta)?)?;
        Ok(())
    }
}
