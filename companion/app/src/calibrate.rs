//! `companion bench --calibrate`: does the benchmark still separate the methods? The criteria were
//! fixed before any learned method ran on benchmark v2 (mission_configs/README.md, "Calibration"):
//! the reference baselines must neither saturate nor fail everywhere, losses must come from
//! tracking as well as from collisions, difficulty must rise with density, and no hard scene may be
//! filtered out.
use crate::bench::{self, BenchArgs, Group};
use crate::report::EpisodeRow;
use anyhow::{bail, Context, Result};
use serde_json::json;
use std::fmt::Write as _;

/// The baselines the criteria are stated on.
pub const METHODS: [&str; 3] = ["direct-chase", "follow-prior", "future-mpc"];

/// One criterion: what it says, what was measured, and whether it holds (`None`: not measurable
/// on the groups that ran, which counts as failing).
pub struct Criterion {
    pub name: String,
    pub bound: String,
    pub measured: String,
    pub holds: Option<bool>,
}

pub fn run(a: &BenchArgs) -> Result<()> {
    let started = std::time::Instant::now();
    let mut a = a.clone();
    a.methods = METHODS.iter().map(|m| m.to_string()).collect();
    if a.mission.is_empty() {
        a.suite = if a.suite.starts_with("v1") { "v1-all".into() } else { "all".into() };
    }
    let groups = bench::prepare(&a)?;
    let result = bench::evaluate(&a, &groups)?;
    bench::write_report(&a, &groups, &result, started)?;
    let criteria = check(&result.0, &groups);
    let md = markdown(&a, &criteria, &groups);
    std::fs::write(a.out.join("calibration.md"), &md).with_context(|| format!("writing {}/calibration.md", a.out.display()))?;
    let js = json!({
        "suite": a.suite,
        "seed": a.seed,
        "criteria": criteria.iter().map(|c| json!({"name": c.name, "bound": c.bound, "measured": c.measured, "holds": c.holds})).collect::<Vec<_>>(),
        "skipped": groups.iter().flat_map(|g| g.skipped.iter().map(|(c, r)| json!({"group": g.mission.name, "candidate": c, "reason": r}))).collect::<Vec<_>>(),
    });
    std::fs::write(a.out.join("calibration.json"), serde_json::to_string_pretty(&js)?).with_context(|| format!("writing {}/calibration.json", a.out.display()))?;
    println!("{md}");
    let failed: Vec<&str> = criteria.iter().filter(|c| c.holds != Some(true)).map(|c| c.name.as_str()).collect();
    if !failed.is_empty() {
        bail!("{} of {} calibration criteria fail: {}", failed.len(), criteria.len(), failed.join("; "));
    }
    eprintln!("all {} calibration criteria hold ({}/calibration.md)", criteria.len(), a.out.display());
    Ok(())
}

/// Mean of `key` over the episodes of (split, method, group).
fn group_mean(rows: &[EpisodeRow], split: &str, method: &str, group: &str, key: &str) -> Option<f64> {
    let v: Vec<f64> = rows.iter().filter(|r| r.split == split && r.method == method && r.group == group).map(|r| r.metrics.get(key)).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Macro mean (over the split's groups) of `key` for `method`.
fn macro_mean(rows: &[EpisodeRow], groups: &[Group], split: &str, method: &str, key: &str) -> Option<f64> {
    let v: Vec<f64> = groups.iter().filter(|g| g.mission.split.as_str() == split).filter_map(|g| group_mean(rows, split, method, &g.mission.name, key)).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Share of the STT@8 loss that is distance, not collision: (1 − CR − STT@8) / (1 − STT@8).
pub fn distance_loss(cr: f64, stt: f64) -> f64 {
    if stt >= 1.0 {
        0.0
    } else {
        (1.0 - cr - stt) / (1.0 - stt)
    }
}

fn fmt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "not measured".into())
}

fn crit(name: impl Into<String>, bound: impl Into<String>, measured: String, holds: Option<bool>) -> Criterion {
    Criterion { name: name.into(), bound: bound.into(), measured, holds }
}

/// Evaluate every criterion on the rows of a calibration run.
pub fn check(rows: &[EpisodeRow], groups: &[Group]) -> Vec<Criterion> {
    let mut out = vec![];
    let id_groups: Vec<&Group> = {
        let mut g: Vec<&Group> = groups.iter().filter(|g| g.mission.split.as_str() == "id").collect();
        g.sort_by(|a, b| a.mission.obstacles.density.total_cmp(&b.mission.obstacles.density));
        g
    };
    let densest = id_groups.last().map(|g| g.mission.name.clone());
    for m in ["follow-prior", "direct-chase"] {
        let stt = macro_mean(rows, groups, "id", m, "STT@8");
        out.push(crit(format!("{m}: ID STT@8"), "≤ 0.80", fmt(stt), stt.map(|v| v <= 0.80)));
        let cr = densest.as_ref().and_then(|g| group_mean(rows, "id", m, g, "CR"));
        out.push(crit(format!("{m}: CR in the densest ID group ({})", densest.as_deref().unwrap_or("none")), "≥ 0.02", fmt(cr), cr.map(|v| v >= 0.02)));
    }
    let mpc_id = macro_mean(rows, groups, "id", "future-mpc", "STT@8");
    let mpc_ood = macro_mean(rows, groups, "ood", "future-mpc", "STT@8");
    out.push(crit("future-mpc: ID STT@8", "in [0.50, 0.92]", fmt(mpc_id), mpc_id.map(|v| (0.50..=0.92).contains(&v))));
    out.push(crit(
        "future-mpc: OOD STT@8 below its ID value",
        format!("< {}", fmt(mpc_id)),
        fmt(mpc_ood),
        mpc_id.zip(mpc_ood).map(|(i, o)| o < i),
    ));
    for m in ["direct-chase", "future-mpc"] {
        let (cr, stt) = (macro_mean(rows, groups, "id", m, "CR"), macro_mean(rows, groups, "id", m, "STT@8"));
        let dl = cr.zip(stt).map(|(c, s)| distance_loss(c, s));
        out.push(crit(format!("{m}: share of the ID STT@8 loss from distance"), "≥ 0.30", fmt(dl), dl.map(|v| v >= 0.30)));
    }
    let per: Vec<(String, f32, Option<f64>)> = id_groups.iter().map(|g| (g.mission.name.clone(), g.mission.obstacles.density, group_mean(rows, "id", "future-mpc", &g.mission.name, "STT@8"))).collect();
    let measured = per.iter().map(|(n, d, v)| format!("{n} ({d}/m²) {}", fmt(*v))).collect::<Vec<_>>().join(", ");
    let values: Option<Vec<f64>> = per.iter().map(|p| p.2).collect();
    let monotone = values.filter(|v| v.len() >= 2).map(|v| v.windows(2).all(|w| w[1] < w[0]));
    out.push(crit("future-mpc: ID STT@8 strictly lower at each density step", "decreasing", measured, monotone));
    for g in groups {
        let tried = g.scenes.len() + g.skipped.len();
        let share = g.skipped.len() as f64 / tried.max(1) as f64;
        out.push(crit(format!("skipped candidate scenes, {}", g.mission.name), "≤ 2 %", format!("{} of {tried} ({:.1} %)", g.skipped.len(), 100.0 * share), Some(share <= 0.02)));
    }
    out
}

fn markdown(a: &BenchArgs, criteria: &[Criterion], groups: &[Group]) -> String {
    let mut md = String::new();
    let source = if a.mission.is_empty() { format!("suite `{}`", a.suite) } else { format!("{} mission files", a.mission.len()) };
    let _ = writeln!(md, "## Benchmark calibration ({source}, episode seed {})\n", a.seed.map(|s| s.to_string()).unwrap_or_else(|| "of each mission".into()));
    let _ = writeln!(md, "| criterion | bound | measured | holds |\n|---|---|---|---|");
    for c in criteria {
        let h = match c.holds {
            Some(true) => "yes",
            Some(false) => "**no**",
            None => "**not measured**",
        };
        let _ = writeln!(md, "| {} | {} | {} | {h} |", c.name, c.bound, c.measured);
    }
    let skipped: Vec<String> = groups.iter().flat_map(|g| g.skipped.iter().map(move |(c, r)| format!("- {} candidate {c}: {r}", g.mission.name))).collect();
    let _ = writeln!(md, "\nSkipped candidates: {}", if skipped.is_empty() { "none".to_string() } else { format!("\n{}", skipped.join("\n")) });
    let _ = writeln!(md, "\nMacro values are means over the split's groups; ID unless stated. Distance share = (1 − CR − STT@8) / (1 − STT@8).");
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_share_of_the_loss() {
        // All loss is collision: none from distance; half the lost steps far from the target: 0.5.
        assert!(distance_loss(0.2, 0.8).abs() < 1e-12);
        assert!((distance_loss(0.1, 0.8) - 0.5).abs() < 1e-12);
        assert_eq!(distance_loss(0.0, 1.0), 0.0);
    }
}
