//! The paper suite's report: our tables beside the paper's numbers (`DIR/tables.md`) and the paper's
//! claims checked on our numbers (`DIR/claims.md`), read from the `summary.json` and `episodes.csv`
//! that `companion bench` wrote into `DIR/main_{id,ood}` and `DIR/bias_{id,ood}`. Paper values are
//! transcribed from ../shared/paper/future_aware_flow_planning.tex (Tables 1, 2, 4, 5, 7, 8, 9, 10, 11).
use anyhow::{Context, Result};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

const K: [&str; 7] = ["ADE", "FDE", "CR", "Smooth", "STT@8", "STR@8", "Time"];
const FOUR: [&str; 4] = ["safeflow", "safeflowmatcher", "future-mpc", "ours"];
const SPLITS: [&str; 2] = ["id", "ood"];

/// Which benchmark the suite ran: the goal line of claims.md differs.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Version {
    V1,
    V2,
}

fn display_name(m: &str) -> &str {
    match m {
        "safeflow" => "SafeFlow",
        "safeflowmatcher" => "SafeFlowMatcher",
        "future-mpc" => "Future-MPC",
        "ours" => "Ours",
        "flow-base" => "base pooled future-conditioned (x-pred)",
        "flow-adapter" => "gated future-adapter",
        "flow-vpred" => "v-pred flow",
        "flow-posthoc" => "adapter + post-hoc RSEPSS",
        "direct-chase" => "direct-chase",
        "follow-prior" => "follow prior (obstacle-blind; flow normalisation centre)",
        "ours-points" => "ours, clearance to raw obstacle samples (geometry ablation)",
        "ours-capsules" => "ours, clearance to capsule tiles (geometry ablation)",
        "ours-paper" => "ours with the paper's point-only RSEPSS (no segment scoring, spreading, paired moves, prefix guard or unseen-space margin)",
        "ours-unseen-free" => "ours with unseen space counted free (obstacles only)",
        "ours-unguarded" => "ours without the executable-prefix guard",
        "ours-hold" => "ours with the prefix guard on the final trajectory only, holding instead of turning round",
        other => other,
    }
}

/// The paper's macro rows (Tables 1, 2, 4, 5): ADE, FDE, CR, Smooth, STT@8, STR@8, Time.
fn paper_macro(split: &str, m: &str) -> Option<[f64; 7]> {
    Some(match (split, m) {
        ("id", "safeflow") => [4.128, 5.622, 0.006, 103.116, 0.938, 0.933, 0.213],
        ("id", "safeflowmatcher") => [6.042, 8.747, 0.000, 113.782, 0.740, 0.469, 0.046],
        ("id", "future-mpc") => [3.881, 3.534, 0.043, 27.555, 0.583, 0.583, 0.125],
        ("id", "ours") => [4.365, 5.448, 0.000, 82.094, 0.960, 0.913, 0.300],
        ("id", "flow-base") => [4.628, 5.032, 0.225, 91.321, 0.148, 0.148, 0.182],
        ("id", "flow-adapter") => [3.462, 4.453, 0.140, 100.280, 0.282, 0.282, 0.184],
        ("id", "flow-vpred") => [7.237, 10.605, 0.098, 28.325, 0.314, 0.074, 0.187],
        ("ood", "safeflow") => [3.518, 3.926, 0.014, 110.019, 0.814, 0.812, 0.199],
        ("ood", "safeflowmatcher") => [5.526, 7.177, 0.010, 121.767, 0.733, 0.562, 0.043],
        ("ood", "future-mpc") => [4.770, 4.288, 0.003, 27.226, 0.958, 0.958, 0.124],
        ("ood", "ours") => [3.653, 3.719, 0.002, 89.830, 0.896, 0.854, 0.287],
        ("ood", "flow-base") => [5.243, 4.822, 0.104, 102.436, 0.416, 0.396, 0.180],
        ("ood", "flow-adapter") => [3.002, 2.698, 0.057, 105.067, 0.642, 0.646, 0.211],
        ("ood", "flow-vpred") => [7.891, 10.292, 0.069, 24.961, 0.350, 0.146, 0.192],
        _ => return None,
    })
}

/// The paper's x-pred row of its x/v ablation, which differs from its base row.
fn paper_xpred(split: &str) -> [f64; 7] {
    if split == "id" {
        [3.947, 5.553, 0.119, 103.361, 0.307, 0.309, 0.187]
    } else {
        [3.490, 3.882, 0.061, 108.478, 0.618, 0.625, 0.190]
    }
}

/// The paper's +8 m future-bias deltas (biased − clean).
fn paper_bias(split: &str, m: &str) -> Option<[f64; 7]> {
    Some(match (split, m) {
        ("id", "flow-adapter") => [0.022, -0.157, 0.011, 5.396, -0.061, -0.061, -0.064],
        ("id", "ours") => [0.058, -0.106, 0.000, 1.518, -0.004, -0.027, -0.072],
        ("ood", "flow-adapter") => [0.069, -0.017, 0.008, 0.918, -0.042, -0.042, 0.006],
        ("ood", "ours") => [0.147, 0.118, -0.001, -0.522, -0.012, -0.021, 0.005],
        _ => return None,
    })
}

/// method → group (or "macro" / "ci") → value, as `companion bench` writes summary.json.
type Summary = BTreeMap<String, BTreeMap<String, Value>>;

fn load(out: &Path, name: &str, split: &str) -> Result<Summary> {
    let p = out.join(name).join("summary.json");
    if !p.exists() {
        return Ok(Summary::new());
    }
    let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
    let v: Value = serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))?;
    match v.get(split) {
        None => Ok(Summary::new()),
        Some(s) => serde_json::from_value(s.clone()).with_context(|| format!("{}: `{split}` is not a method → group map", p.display())),
    }
}

fn metric(res: &BTreeMap<String, Value>, group: &str, k: &str) -> Option<f64> {
    res.get(group)?.get(k)?.as_f64()
}

fn row(vals: &[Option<f64>]) -> String {
    vals.iter().map(|v| v.map_or("—".to_string(), |v| format!("{v:.3}"))).collect::<Vec<_>>().join(" | ")
}

fn some(v: &[f64]) -> Vec<Option<f64>> {
    v.iter().map(|x| Some(*x)).collect()
}

struct Results {
    main: BTreeMap<&'static str, Summary>,
    bias: BTreeMap<&'static str, Summary>,
}

impl Results {
    fn get(&self, split: &str, m: &str, k: &str) -> Option<f64> {
        metric(self.main.get(split)?.get(m)?, "macro", k)
    }
    fn have(&self, split: &str, ms: &[&str]) -> bool {
        ms.iter().all(|m| self.get(split, m, "CR").is_some())
    }
    /// `get` for methods `have` has checked.
    fn g(&self, split: &str, m: &str, k: &str) -> f64 {
        self.get(split, m, k).unwrap_or(f64::NAN)
    }
}

/// Write `out/tables.md` and `out/claims.md`; returns the claims text.
pub fn write(out: &Path, version: Version) -> Result<String> {
    let mut r = Results { main: BTreeMap::new(), bias: BTreeMap::new() };
    for s in SPLITS {
        r.main.insert(s, load(out, &format!("main_{s}"), s)?);
        r.bias.insert(s, load(out, &format!("bias_{s}"), s)?);
    }
    let tables = tables(&r);
    let claims = claims(out, &r, version)?;
    std::fs::write(out.join("tables.md"), tables).with_context(|| format!("writing {}/tables.md", out.display()))?;
    std::fs::write(out.join("claims.md"), &claims).with_context(|| format!("writing {}/claims.md", out.display()))?;
    Ok(claims)
}

fn tables(r: &Results) -> String {
    let mut lines = vec!["# Paper tables: ours (measured) beside the paper's\n".to_string()];
    let head = K.join(" | ");
    let rule = "---|".repeat(K.len());
    for split in SPLITS {
        let ours = &r.main[split];
        lines.push(format!("\n## {} macro\n\n| Method | source | {head} |\n|---|---|{rule}", split.to_uppercase()));
        for (m, res) in ours {
            lines.push(format!("| {} | ours | {} |", display_name(m), row(&K.map(|k| metric(res, "macro", k)))));
            if let Some(p) = paper_macro(split, m) {
                lines.push(format!("| {} | paper | {} |", display_name(m), row(&some(&p))));
            }
        }
        let groups: Vec<&String> = ours.values().next().map(|res| res.keys().filter(|g| *g != "macro" && *g != "ci").collect()).unwrap_or_default();
        for g in groups {
            lines.push(format!("\n### {g}\n\n| Method | {head} |\n|---|{rule}"));
            for (m, res) in ours {
                lines.push(format!("| {} | {} |", display_name(m), row(&K.map(|k| metric(res, g, k)))));
            }
        }
        lines.push(format!("\n### {} bootstrap (macro, mean (SE) [95% CI])\n\n| Method | FDE | CR | STT@8 | STR@8 |\n|---|---|---|---|---|", split.to_uppercase()));
        for (m, res) in ours {
            let c = res.get("ci").and_then(|c| c.get("macro"));
            let cell = |k: &str| {
                let f = |q: &str| c.and_then(|c| c.get(k)).and_then(|v| v.get(q)).and_then(Value::as_f64).map_or("—".to_string(), |v| format!("{v:.3}"));
                format!("{} ({}) [{}, {}]", f("mean"), f("se"), f("lo"), f("hi"))
            };
            lines.push(format!("| {} | {} |", display_name(m), ["FDE", "CR", "STT@8", "STR@8"].map(cell).join(" | ")));
        }
        let bias = &r.bias[split];
        if !bias.is_empty() {
            let dhead = K.map(|k| format!("Δ{k}")).join(" | ");
            lines.push(format!("\n### {} biased futures (+8 m): Δ vs clean\n\n| Variant | source | {dhead} |\n|---|---|{rule}", split.to_uppercase()));
            for (m, res) in bias {
                let Some(clean) = ours.get(m) else { continue };
                let d = K.map(|k| Some(metric(res, "macro", k)? - metric(clean, "macro", k)?));
                lines.push(format!("| {} | ours | {} |", display_name(m), row(&d)));
                if let Some(p) = paper_bias(split, m) {
                    lines.push(format!("| {} | paper | {} |", display_name(m), row(&some(&p))));
                }
            }
        }
        if ours.contains_key("flow-base") {
            lines.push(format!("\n(The paper's x/v ablation x-pred row: {}.)", row(&some(&paper_xpred(split)))));
        }
    }
    lines.join("\n") + "\n"
}

/// Episodes of `m` with any collision, (touched, total), from `main_<split>/episodes.csv`.
fn touched(out: &Path, split: &str, m: &str) -> Result<Option<(usize, usize)>> {
    let p = out.join(format!("main_{split}")).join("episodes.csv");
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).with_context(|| format!("{}: no `{name}` column", p.display()));
    let (im, ic) = (col("method")?, col("collided")?);
    let (mut hit, mut total) = (0, 0);
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        if f.get(im) != Some(&m) {
            continue;
        }
        let c: u32 = f.get(ic).and_then(|v| v.parse().ok()).with_context(|| format!("{}: line {}: `collided` is not a count", p.display(), n + 2))?;
        total += 1;
        hit += usize::from(c > 0);
    }
    Ok(Some((hit, total)))
}

/// CR as the paper reports it, rounded to three decimals.
fn cr3(v: f64) -> String {
    format!("{v:.3}")
}

fn claims(out: &Path, r: &Results, version: Version) -> Result<String> {
    let mut lines = vec!["# Claims of the paper, checked on our numbers\n".to_string()];
    let mut claim = |text: String, ok: Option<bool>| {
        let verdict = match ok {
            Some(true) => "holds",
            Some(false) => "does not hold",
            None => "not measured",
        };
        lines.push(format!("- **{verdict}** — {text}"));
    };
    let when = |cond: bool, f: &dyn Fn() -> bool| if cond { Some(f()) } else { None };
    let max4 = |s: &str, k: &str| FOUR.iter().map(|m| r.g(s, m, k)).fold(f64::NEG_INFINITY, f64::max);
    let min4 = |s: &str, k: &str| FOUR.iter().map(|m| r.g(s, m, k)).fold(f64::INFINITY, f64::min);

    let note = match touched(out, "id", "ours")? {
        Some((hit, total)) => format!(" (CR rounded to 3 decimals as the paper reports it; {hit} of {total} episodes touch an obstacle)"),
        None => String::new(),
    };
    claim(format!("Ours has zero ID collision rate (CR = 0.000).{note}"), r.get("id", "ours", "CR").map(|c| cr3(c) == "0.000"));
    claim("Ours has the highest ID STT@8 of the four methods.".into(), when(r.have("id", &FOUR), &|| r.g("id", "ours", "STT@8") >= max4("id", "STT@8")));
    claim("Ours has the lowest OOD macro collision rate of the four methods.".into(), when(r.have("ood", &FOUR), &|| r.g("ood", "ours", "CR") <= min4("ood", "CR")));
    claim("Ours has the best OOD macro FDE of the four methods.".into(), when(r.have("ood", &FOUR), &|| r.g("ood", "ours", "FDE") <= min4("ood", "FDE")));
    let both = r.have("id", &FOUR) && r.have("ood", &FOUR);
    claim("Future-MPC is the smoothest (lowest jerk) in ID and OOD.".into(), when(both, &|| SPLITS.iter().all(|s| r.g(s, "future-mpc", "Smooth") <= min4(s, "Smooth"))));
    claim("SafeFlowMatcher is the fastest per replan.".into(), when(both, &|| SPLITS.iter().all(|s| r.g(s, "safeflowmatcher", "Time") <= min4(s, "Time"))));
    for s in SPLITS {
        let u = s.to_uppercase();
        let g = |m: &str, k: &str| r.g(s, m, k);
        if r.have(s, &["flow-base", "flow-adapter"]) {
            claim(format!("{u}: the adapter lowers ADE and FDE before repair (flow-adapter vs flow-base)."), Some(g("flow-adapter", "ADE") < g("flow-base", "ADE") && g("flow-adapter", "FDE") < g("flow-base", "FDE")));
            claim(format!("{u}: the adapter lowers CR and raises STT@8 before repair."), Some(g("flow-adapter", "CR") < g("flow-base", "CR") && g("flow-adapter", "STT@8") > g("flow-base", "STT@8")));
        }
        if r.have(s, &["flow-adapter", "ours"]) {
            claim(format!("{u}: embedded RSEPSS removes nearly all dense collisions (ours CR ≤ 0.1 × adapter CR, or both 0)."), Some(g("ours", "CR") <= 0.1 * g("flow-adapter", "CR") || g("ours", "CR") == 0.0));
            claim(format!("{u}: embedded RSEPSS raises STT@8."), Some(g("ours", "STT@8") > g("flow-adapter", "STT@8")));
        }
        if r.have(s, &["flow-base", "flow-vpred"]) {
            claim(format!("{u}: x-pred has lower ADE/FDE than v-pred."), Some(g("flow-base", "ADE") < g("flow-vpred", "ADE") && g("flow-base", "FDE") < g("flow-vpred", "FDE")));
        }
        if r.have(s, &["ours", "follow-prior"]) {
            claim(
                format!("(ours, not the paper's) {u}: ours improves on the obstacle-blind follow prior its network is normalised around (CR ≤ and STT@8 ≥)."),
                Some(g("ours", "CR") <= g("follow-prior", "CR") && g("ours", "STT@8") >= g("follow-prior", "STT@8")),
            );
        }
        if r.have(s, &["ours", "ours-points"]) {
            claim(format!("(ours, not the paper's) {u}: measuring clearance to shapes fitted to the obstacle samples lowers CR vs the raw samples."), Some(g("ours", "CR") < g("ours-points", "CR")));
        }
        if r.have(s, &["ours", "ours-capsules"]) {
            claim(
                format!("(ours, not the paper's) {u}: covering cylinders (the default, chosen on seed 7) raise STT@8 over capsule tiles without raising CR."),
                Some(g("ours", "STT@8") > g("ours-capsules", "STT@8") && g("ours", "CR") <= g("ours-capsules", "CR")),
            );
        }
        if r.have(s, &["ours", "ours-paper"]) {
            claim(
                format!("(ours, not the paper's) {u}: our RSEPSS extensions (segment scoring, spreading, paired moves, prefix guard, unseen-space margin) lower CR vs the paper's point-only RSEPSS."),
                Some(g("ours", "CR") < g("ours-paper", "CR")),
            );
        }
        if r.have(s, &["ours", "ours-unguarded"]) {
            claim(format!("(ours, not the paper's) {u}: the executable-prefix guard lowers CR vs ours without it."), Some(g("ours", "CR") < g("ours-unguarded", "CR")));
        }
        if r.have(s, &["ours", "ours-unseen-free"]) {
            claim(
                format!("(ours, not the paper's) {u}: keeping the executable prefix inside seen space (chosen on seed 7) lowers CR vs counting unseen space free."),
                Some(g("ours", "CR") < g("ours-unseen-free", "CR")),
            );
        }
        if r.have(s, &["ours", "ours-hold"]) {
            claim(
                format!("(ours, not the paper's) {u}: turning stopped prefix segments round obstacles (chosen on seed 7) raises STT@8 over holding without raising CR."),
                Some(g("ours", "STT@8") > g("ours-hold", "STT@8") && g("ours", "CR") <= g("ours-hold", "CR")),
            );
        }
        if r.have(s, &["ours", "flow-posthoc"]) {
            claim(format!("{u}: embedding RSEPSS beats post-hoc repair on STT@8."), Some(g("ours", "STT@8") > g("flow-posthoc", "STT@8")));
        }
        let biased = r.bias[s].get("ours").and_then(|res| metric(res, "macro", "CR"));
        if let (Some(b), Some(c)) = (biased, r.get(s, "ours", "CR")) {
            claim(format!("{u}: with RSEPSS, an 8 m future bias leaves CR essentially unchanged (|ΔCR| ≤ 0.01)."), Some((b - c).abs() <= 0.01));
        }
    }
    let cr = |s: &str| r.get(s, "ours", "CR");
    let stt = |s: &str| r.g(s, "ours", "STT@8");
    match version {
        Version::V1 => claim(
            "Goal (issue 4): ours CR = 0.000 in ID and OOD, STT@8 ≥ 0.97 ID and ≥ 0.96 OOD.".into(),
            match (cr("id"), cr("ood")) {
                (Some(i), Some(o)) => Some(cr3(i) == "0.000" && cr3(o) == "0.000" && stt("id") >= 0.97 && stt("ood") >= 0.96),
                _ => None,
            },
        ),
        Version::V2 => {
            claim(
                "Goal (v2): ours CR = 0.000 in ID and ≤ 0.002 in OOD.".into(),
                match (cr("id"), cr("ood")) {
                    (Some(i), Some(o)) => Some(cr3(i) == "0.000" && o <= 0.002),
                    _ => None,
                },
            );
            claim("Goal (v2): ours has the highest ID STT@8 of the four methods and OOD STT@8 ≥ Future-MPC's.".into(), when(both, &|| stt("id") >= max4("id", "STT@8") && stt("ood") >= r.g("ood", "future-mpc", "STT@8")));
            claim(
                "Goal (v2): ours STT@8 ≥ follow-prior's + 0.10 in ID and in OOD.".into(),
                when(SPLITS.iter().all(|s| r.have(s, &["ours", "follow-prior"])), &|| SPLITS.iter().all(|s| stt(s) >= r.g(s, "follow-prior", "STT@8") + 0.10)),
            );
        }
    }
    Ok(lines.join("\n") + "\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed v1 paper suite's tables and claims are reproduced from its summaries.
    #[test]
    fn reproduces_the_committed_v1_report() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/results/paper");
        let dir = std::env::temp_dir().join(format!("fafp_paper_report_test_{}", std::process::id()));
        for sub in ["main_id", "main_ood", "bias_id", "bias_ood"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
            for f in ["summary.json", "episodes.csv"] {
                let p = src.join(sub).join(f);
                if p.exists() {
                    std::fs::copy(&p, dir.join(sub).join(f)).unwrap();
                }
            }
        }
        write(&dir, Version::V1).unwrap();
        for f in ["tables.md", "claims.md"] {
            // Labels changed after that run: two named the history, not the variant; the paper's RSEPSS now lists one more extension it lacks.
            let want = std::fs::read_to_string(src.join(f))
                .unwrap()
                .replace("(geometry ablation; the default in sessions 4–7)", "(geometry ablation)")
                .replace("a prefix guard that holds instead of turning round (ours in sessions 7–8)", "the prefix guard on the final trajectory only, holding instead of turning round")
                .replace("paired moves or prefix guard)", "paired moves, prefix guard or unseen-space margin)")
                .replace("paired moves, prefix guard) lower CR", "paired moves, prefix guard, unseen-space margin) lower CR");
            let got = std::fs::read_to_string(dir.join(f)).unwrap();
            assert_eq!(got, want, "{f} differs");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_runs_are_not_measured_and_a_bad_summary_is_an_error() {
        let dir = std::env::temp_dir().join(format!("fafp_paper_report_empty_{}", std::process::id()));
        std::fs::create_dir_all(dir.join("main_id")).unwrap();
        let claims = write(&dir, Version::V2).unwrap();
        assert!(claims.contains("**not measured** — Ours has zero ID collision rate"));
        assert!(!claims.contains("**holds**"));
        std::fs::write(dir.join("main_id/summary.json"), "{\"id\": [1, 2]}").unwrap();
        let err = format!("{:#}", write(&dir, Version::V2).unwrap_err());
        assert!(err.contains("main_id/summary.json"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
