//! `companion bench --suite paper --out DIR`: the paper's tables and figures from our runs, in one
//! command. Main ID/OOD comparison with every ablation variant, the biased-future stress test, the
//! tables beside the paper's numbers with the claims checked (`DIR/tables.md`, `DIR/claims.md`, by
//! [`paper_report`]), and the qualitative figures as PNG. `--suite paper` runs it on benchmark v2,
//! `--suite v1-paper` on v1. `--episodes-per-group N` shortens every run.
use crate::bench::{self, BenchArgs};
use crate::missions;
use crate::paper_report::{self, Version};
use crate::plot::plot_mission;
use anyhow::{Context, Result};

/// Methods of the main comparison: the four of the paper, the ablation variants (with ours'
/// RSEPSS ablations `ours-paper`, `ours-unguarded`, `ours-hold` and `ours-unseen-free` and obstacle-geometry ablations
/// `ours-points` and `ours-capsules`), and two references (the obstacle-blind follow prior and the
/// naive direct chase).
pub const MAIN_METHODS: [&str; 16] = [
    "safeflow", "safeflowmatcher", "future-mpc", "ours", "flow-base", "flow-adapter", "flow-vpred", "flow-posthoc", "ours-paper", "ours-unguarded", "ours-hold", "ours-unseen-free",
    "ours-points", "ours-capsules", "follow-prior", "direct-chase",
];
const FOUR: [&str; 4] = ["safeflow", "safeflowmatcher", "future-mpc", "ours"];

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// The suite names `paper_suite::run` answers to, and the benchmark version each runs.
pub const SUITES: [(&str, Version); 2] = [("paper", Version::V2), ("v1-paper", Version::V1)];

fn mission(version: Version, name: &str) -> Result<fafp_bench::mission::Mission> {
    let files = match version {
        Version::V1 => &missions::EMBEDDED_V1[..],
        Version::V2 => &missions::EMBEDDED[..],
    };
    let (f, t) = files.iter().find(|(f, _)| f.trim_start_matches("v1/").trim_end_matches(".toml") == name).with_context(|| format!("embedded mission {name}"))?;
    missions::parse(f, t)
}

pub fn run(a: &BenchArgs, version: Version) -> Result<()> {
    let started = std::time::Instant::now();
    let out = &a.out;
    let prefix = if version == Version::V1 { "v1-" } else { "" };
    let sub = |suite: &str, methods: &[&str], bias: f32, dir: &str| BenchArgs {
        suite: suite.into(),
        methods: strings(methods),
        out: out.join(dir),
        seed: a.seed,
        episodes_per_group: a.episodes_per_group,
        mission: vec![],
        threads: a.threads,
        future_bias: bias,
        predictor: a.predictor.clone(),
        resamples: a.resamples,
        noise_scale: a.noise_scale,
        contacts: a.contacts,
        calibrate: false,
        trail_guide: a.trail_guide,
        as_flown: a.as_flown,
        tracked: a.tracked,
        companion_config: a.companion_config.clone(),
    };
    for split in ["id", "ood"] {
        eprintln!("== paper suite: main {split}");
        let suite = format!("{prefix}{split}");
        let main = sub(&suite, &MAIN_METHODS, 0.0, &format!("main_{split}"));
        let t = std::time::Instant::now();
        // One scene generation per split serves the main and the biased-future runs.
        let groups = bench::prepare(&main)?;
        bench::run_groups(&main, &groups, t)?;
        eprintln!("== paper suite: biased futures (+8 m) {split}");
        bench::run_groups(&sub(&suite, &["flow-adapter", "ours"], 8.0, &format!("bias_{split}")), &groups, std::time::Instant::now())?;
    }
    eprintln!("== paper suite: figures");
    let four = strings(&FOUR);
    plot_mission(&mission(version, "id_forest_low")?, 0, &four, &out.join("fig_id_low_four_methods.png"), false)?;
    for g in ["ood_shape", "ood_distribution", "ood_speed", "ood_combined"] {
        plot_mission(&mission(version, g)?, 0, &four, &out.join(format!("fig_{g}.png")), false)?;
    }
    plot_mission(&mission(version, "id_forest_high")?, 0, &strings(&["flow-adapter", "ours"]), &out.join("fig_rsepss_on_off.png"), false)?;
    eprint!("{}", paper_report::write(out, version)?);
    eprintln!("paper suite: {:.0} s wall; tables: {}/tables.md, claims: {}/claims.md", started.elapsed().as_secs_f64(), out.display(), out.display());
    Ok(())
}
