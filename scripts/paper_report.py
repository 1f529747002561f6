#!/usr/bin/env python3
"""Paper tables side by side with ours, and the paper's claims checked on our numbers.

    scripts/paper_report.py OUT      # OUT holds main_id/, main_ood/, bias_id/, bias_ood/ from companion bench

Writes OUT/tables.md and OUT/claims.md. Paper values are transcribed from
../shared/paper/future_aware_flow_planning.tex (Tables 1, 2, 4, 5, 7, 8, 9, 10, 11)."""
import csv
import json
import sys
from pathlib import Path

K = ["ADE", "FDE", "CR", "Smooth", "STT@8", "STR@8", "Time"]
NAMES = {"safeflow": "SafeFlow", "safeflowmatcher": "SafeFlowMatcher", "future-mpc": "Future-MPC", "ours": "Ours",
         "flow-base": "base pooled future-conditioned (x-pred)", "flow-adapter": "gated future-adapter",
         "flow-vpred": "v-pred flow", "flow-posthoc": "adapter + post-hoc RSEPSS", "direct-chase": "direct-chase",
         "follow-prior": "follow prior (obstacle-blind; flow normalisation centre)",
         "ours-points": "ours, clearance to raw obstacle samples (geometry ablation)",
         "ours-capsules": "ours, clearance to capsule tiles (geometry ablation; the earlier default)",
         "ours-paper": "ours with the paper's point-only RSEPSS (no segment scoring, spreading, paired moves or prefix guard)",
         "ours-unguarded": "ours without the executable-prefix guard",
         "ours-hold": "ours with a prefix guard that holds instead of turning round (the earlier ours)"}
PAPER = {
    ("id", "macro"): {"safeflow": [4.128, 5.622, 0.006, 103.116, 0.938, 0.933, 0.213], "safeflowmatcher": [6.042, 8.747, 0.000, 113.782, 0.740, 0.469, 0.046],
                      "future-mpc": [3.881, 3.534, 0.043, 27.555, 0.583, 0.583, 0.125], "ours": [4.365, 5.448, 0.000, 82.094, 0.960, 0.913, 0.300],
                      "flow-base": [4.628, 5.032, 0.225, 91.321, 0.148, 0.148, 0.182], "flow-adapter": [3.462, 4.453, 0.140, 100.280, 0.282, 0.282, 0.184],
                      "flow-vpred": [7.237, 10.605, 0.098, 28.325, 0.314, 0.074, 0.187]},
    ("ood", "macro"): {"safeflow": [3.518, 3.926, 0.014, 110.019, 0.814, 0.812, 0.199], "safeflowmatcher": [5.526, 7.177, 0.010, 121.767, 0.733, 0.562, 0.043],
                       "future-mpc": [4.770, 4.288, 0.003, 27.226, 0.958, 0.958, 0.124], "ours": [3.653, 3.719, 0.002, 89.830, 0.896, 0.854, 0.287],
                       "flow-base": [5.243, 4.822, 0.104, 102.436, 0.416, 0.396, 0.180], "flow-adapter": [3.002, 2.698, 0.057, 105.067, 0.642, 0.646, 0.211],
                       "flow-vpred": [7.891, 10.292, 0.069, 24.961, 0.350, 0.146, 0.192]},
}
# The paper's x-pred row of the x/v ablation differs from its base row; we compare flow-base to both.
PAPER_XPRED = {"id": [3.947, 5.553, 0.119, 103.361, 0.307, 0.309, 0.187], "ood": [3.490, 3.882, 0.061, 108.478, 0.618, 0.625, 0.190]}
PAPER_BIAS = {("id", "flow-adapter"): [0.022, -0.157, 0.011, 5.396, -0.061, -0.061, -0.064], ("id", "ours"): [0.058, -0.106, 0.000, 1.518, -0.004, -0.027, -0.072],
              ("ood", "flow-adapter"): [0.069, -0.017, 0.008, 0.918, -0.042, -0.042, 0.006], ("ood", "ours"): [0.147, 0.118, -0.001, -0.522, -0.012, -0.021, 0.005]}


def load(out, name, split):
    p = out / name / "summary.json"
    return json.loads(p.read_text()).get(split, {}) if p.exists() else {}


def row(vals):
    return " | ".join("—" if v is None else f"{v:.3f}" for v in vals)


def main():
    out = Path(sys.argv[1])
    lines, claims = ["# Paper tables: ours (measured) beside the paper's\n"], ["# Claims of the paper, checked on our numbers\n"]
    ours = {s: load(out, f"main_{s}", s) for s in ("id", "ood")}
    bias = {s: load(out, f"bias_{s}", s) for s in ("id", "ood")}
    for split in ("id", "ood"):
        lines.append(f"\n## {split.upper()} macro\n\n| Method | source | " + " | ".join(K) + " |\n|---|---|" + "---|" * len(K))
        for m, res in ours[split].items():
            lines.append(f"| {NAMES.get(m, m)} | ours | {row([res['macro'][k] for k in K])} |")
            if m in PAPER[(split, "macro")]:
                lines.append(f"| {NAMES.get(m, m)} | paper | {row(PAPER[(split, 'macro')][m])} |")
        groups = [g for g in next(iter(ours[split].values()), {}) if g not in ("macro", "ci")]
        for g in groups:
            lines.append(f"\n### {g}\n\n| Method | " + " | ".join(K) + " |\n|---|" + "---|" * len(K))
            for m, res in ours[split].items():
                lines.append(f"| {NAMES.get(m, m)} | {row([res[g][k] for k in K])} |")
        lines.append(f"\n### {split.upper()} bootstrap (macro, mean (SE) [95% CI])\n\n| Method | FDE | CR | STT@8 | STR@8 |\n|---|---|---|---|---|")
        for m, res in ours[split].items():
            c = res["ci"]["macro"]
            lines.append(f"| {NAMES.get(m, m)} | " + " | ".join(f"{c[k]['mean']:.3f} ({c[k]['se']:.3f}) [{c[k]['lo']:.3f}, {c[k]['hi']:.3f}]" for k in ("FDE", "CR", "STT@8", "STR@8")) + " |")
        if split in bias and bias[split]:
            lines.append(f"\n### {split.upper()} biased futures (+8 m): Δ vs clean\n\n| Variant | source | " + " | ".join("Δ" + k for k in K) + " |\n|---|---|" + "---|" * len(K))
            for m, res in bias[split].items():
                if m in ours[split]:
                    d = [res["macro"][k] - ours[split][m]["macro"][k] for k in K]
                    lines.append(f"| {NAMES.get(m, m)} | ours | {row(d)} |")
                    if (split, m) in PAPER_BIAS:
                        lines.append(f"| {NAMES.get(m, m)} | paper | {row(PAPER_BIAS[(split, m)])} |")
        if "flow-base" in ours[split]:
            lines.append(f"\n(The paper's x/v ablation x-pred row: {row(PAPER_XPRED[split])}.)")

    def get(split, m, k):
        try:
            return ours[split][m]["macro"][k]
        except KeyError:
            return None

    def claim(text, ok):
        claims.append(f"- **{'holds' if ok else ('does not hold' if ok is not None else 'not measured')}** — {text}")

    four = ["safeflow", "safeflowmatcher", "future-mpc", "ours"]
    have = lambda split, ms: all(get(split, m, "CR") is not None for m in ms)
    def touched(split, m):
        """Episodes of `m` with any collision: (touched, total), from main_<split>/episodes.csv."""
        p = out / f"main_{split}" / "episodes.csv"
        if not p.exists():
            return None
        rows = [r for r in csv.DictReader(p.open()) if r["method"] == m]
        return sum(int(r["collided"]) for r in rows), len(rows)

    t = touched("id", "ours")
    note = f" (CR rounded to 3 decimals as the paper reports it; {t[0]} of {t[1]} episodes touch an obstacle)" if t else ""
    claim("Ours has zero ID collision rate (CR = 0.000)." + note, None if get("id", "ours", "CR") is None else round(get("id", "ours", "CR"), 3) == 0.0)
    claim("Ours has the highest ID STT@8 of the four methods.", (get("id", "ours", "STT@8") >= max(get("id", m, "STT@8") for m in four)) if have("id", four) else None)
    claim("Ours has the lowest OOD macro collision rate of the four methods.", (get("ood", "ours", "CR") <= min(get("ood", m, "CR") for m in four)) if have("ood", four) else None)
    claim("Ours has the best OOD macro FDE of the four methods.", (get("ood", "ours", "FDE") <= min(get("ood", m, "FDE") for m in four)) if have("ood", four) else None)
    claim("Future-MPC is the smoothest (lowest jerk) in ID and OOD.", (all(get(s, "future-mpc", "Smooth") <= min(get(s, m, "Smooth") for m in four) for s in ("id", "ood"))) if have("id", four) and have("ood", four) else None)
    claim("SafeFlowMatcher is the fastest per replan.", (all(get(s, "safeflowmatcher", "Time") <= min(get(s, m, "Time") for m in four) for s in ("id", "ood"))) if have("id", four) and have("ood", four) else None)
    for s in ("id", "ood"):
        if have(s, ["flow-base", "flow-adapter"]):
            claim(f"{s.upper()}: the adapter lowers ADE and FDE before repair (flow-adapter vs flow-base).", get(s, "flow-adapter", "ADE") < get(s, "flow-base", "ADE") and get(s, "flow-adapter", "FDE") < get(s, "flow-base", "FDE"))
            claim(f"{s.upper()}: the adapter lowers CR and raises STT@8 before repair.", get(s, "flow-adapter", "CR") < get(s, "flow-base", "CR") and get(s, "flow-adapter", "STT@8") > get(s, "flow-base", "STT@8"))
        if have(s, ["flow-adapter", "ours"]):
            claim(f"{s.upper()}: embedded RSEPSS removes nearly all dense collisions (ours CR ≤ 0.1 × adapter CR, or both 0).", get(s, "ours", "CR") <= 0.1 * get(s, "flow-adapter", "CR") or get(s, "ours", "CR") == 0.0)
            claim(f"{s.upper()}: embedded RSEPSS raises STT@8.", get(s, "ours", "STT@8") > get(s, "flow-adapter", "STT@8"))
        if have(s, ["flow-base", "flow-vpred"]):
            claim(f"{s.upper()}: x-pred has lower ADE/FDE than v-pred.", get(s, "flow-base", "ADE") < get(s, "flow-vpred", "ADE") and get(s, "flow-base", "FDE") < get(s, "flow-vpred", "FDE"))
        if have(s, ["ours", "follow-prior"]):
            claim(f"(ours, not the paper's) {s.upper()}: ours improves on the obstacle-blind follow prior its network is normalised around (CR ≤ and STT@8 ≥).",
                  get(s, "ours", "CR") <= get(s, "follow-prior", "CR") and get(s, "ours", "STT@8") >= get(s, "follow-prior", "STT@8"))
        if have(s, ["ours", "ours-points"]):
            claim(f"(ours, not the paper's) {s.upper()}: measuring clearance to shapes fitted to the obstacle samples lowers CR vs the raw samples.",
                  get(s, "ours", "CR") < get(s, "ours-points", "CR"))
        if have(s, ["ours", "ours-capsules"]):
            claim(f"(ours, not the paper's) {s.upper()}: covering cylinders (the default, chosen on seed 7) raise STT@8 over capsule tiles without raising CR.",
                  get(s, "ours", "STT@8") > get(s, "ours-capsules", "STT@8") and get(s, "ours", "CR") <= get(s, "ours-capsules", "CR"))
        if have(s, ["ours", "ours-paper"]):
            claim(f"(ours, not the paper's) {s.upper()}: our RSEPSS extensions (segment scoring, spreading, paired moves, prefix guard) lower CR vs the paper's point-only RSEPSS.",
                  get(s, "ours", "CR") < get(s, "ours-paper", "CR"))
        if have(s, ["ours", "ours-unguarded"]):
            claim(f"(ours, not the paper's) {s.upper()}: the executable-prefix guard lowers CR vs ours without it.",
                  get(s, "ours", "CR") < get(s, "ours-unguarded", "CR"))
        if have(s, ["ours", "ours-hold"]):
            claim(f"(ours, not the paper's) {s.upper()}: turning stopped prefix segments round obstacles (chosen on seed 7) raises STT@8 over holding without raising CR.",
                  get(s, "ours", "STT@8") > get(s, "ours-hold", "STT@8") and get(s, "ours", "CR") <= get(s, "ours-hold", "CR"))
        if have(s, ["ours", "flow-posthoc"]):
            claim(f"{s.upper()}: embedding RSEPSS beats post-hoc repair on STT@8.", get(s, "ours", "STT@8") > get(s, "flow-posthoc", "STT@8"))
        if bias.get(s) and "ours" in bias[s] and "ours" in ours[s]:
            d = bias[s]["ours"]["macro"]["CR"] - ours[s]["ours"]["macro"]["CR"]
            claim(f"{s.upper()}: with RSEPSS, an 8 m future bias leaves CR essentially unchanged (|ΔCR| ≤ 0.01).", abs(d) <= 0.01)
    claim("Goal (issue 4): ours CR = 0.000 in ID and OOD, STT@8 ≥ 0.97 ID and ≥ 0.96 OOD.",
          None if get("id", "ours", "CR") is None or get("ood", "ours", "CR") is None else
          round(get("id", "ours", "CR"), 3) == 0 and round(get("ood", "ours", "CR"), 3) == 0 and get("id", "ours", "STT@8") >= 0.97 and get("ood", "ours", "STT@8") >= 0.96)
    (out / "tables.md").write_text("\n".join(lines) + "\n")
    (out / "claims.md").write_text("\n".join(claims) + "\n")
    print("\n".join(claims))


if __name__ == "__main__":
    main()
