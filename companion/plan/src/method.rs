//! A planning method as data: which planner, which network, which safety layer with which settings.
//! A benchmark row, an ablation and a flight all name a [`Method`]: a preset by name
//! ([`Method::preset`]: the paper's methods and our ablations) or a TOML file of the same struct
//! ([`Method::from_toml`]), so what flies is what was benchmarked.
//!
//! ```toml
//! planner = "flow"          # flow, or a hand-designed planner: future-mpc | direct-chase | follow-prior
//! network = "adapter"       # flow only: base | adapter | vpred
//! steps = 12                # flow only: sampling steps
//! noise_scale = 0.25        # flow only: initial-noise temperature
//! candidates = 1            # flow only: complete samples per replan, the best-scoring kept (flow::selection)
//! geometry = "cylinders"    # flow only: points | cylinders | capsules (what the safety layer measures against)
//! [safety]                  # flow only; absent = none
//! kind = "embedded"         # none | embedded | post-hoc | safeflow | safeflowmatcher
//! segments = true           # RSEPSS settings (embedded, post-hoc); unnamed ones are the paper's
//! [shaping]                 # any planner; absent = plans executed as sampled (the paper's protocol)
//! clearance_margin_m = 0.2  # what flight does to each plan, every field given: flight_shaping.rs
//! ```
//!
//! `companion run` flies a method with its `[shaping]`, or with its config's `[planning]` when the
//! method has none; `companion method --flown` prints that whole method, and the benchmark runs it.
use crate::flight_shaping::FlightShaping;
use crate::flow::rsepss::RsepssConfig;
use crate::flow::sampler::{CbfConfig, Safety, SamplerConfig, NOISE_SCALE};
use crate::safety::clearance::Geometry;
use serde::{Deserialize, Serialize};

/// `planner` of a flow method: a learned network sampled by `flow::sampler` with the method's safety
/// layer. Any other `planner` names a hand-designed planner of [`crate::planners`] (`future-mpc`,
/// `direct-chase`, `follow-prior`, and whatever [`crate::planners::make`] builds).
pub const FLOW: &str = "flow";

/// Which trained flow network a flow method samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Network {
    /// x-pred Transformer with pooled future conditioning (`flow-base`).
    Base,
    /// `Base` with the gated future adapter (`flow-adapter`; what every safe flow method samples).
    Adapter,
    /// The velocity-prediction ablation (`flow-vpred`).
    Vpred,
}

impl Network {
    /// The name of the network's weights (weights/<name>.safetensors).
    pub fn weights_name(self) -> &'static str {
        match self {
            Network::Base => "flow-base",
            Network::Adapter => "flow-adapter",
            Network::Vpred => "flow-vpred",
        }
    }
}

/// A planning method. The fields after `planner` apply to flow methods only; a hand-designed planner
/// that sets one is refused, so a file means what it says.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Method {
    /// `flow` or a name in [`crate::planners::NAMES`].
    pub planner: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<Network>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_scale: Option<f32>,
    /// Candidate budget ([`SamplerConfig::candidates`]); absent = 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub candidates: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geometry: Option<Geometry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<Safety>,
    /// What is done to each plan before it is flown; `None`: executed as sampled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shaping: Option<FlightShaping>,
}

/// Most candidates a method may sample per replan (each costs a full sampling loop).
pub const MAX_CANDIDATES: usize = 16;

/// The flow methods that differ from `flow-adapter` only in their safety layer (the paper's
/// controlled comparison).
const SAFE_FLOW_BASES: [&str; 4] = ["ours", "flow-posthoc", "safeflow", "safeflowmatcher"];

/// The RSEPSS ablations of `ours` and `flow-posthoc`: (suffix, settings).
fn rsepss_variants() -> [(&'static str, RsepssConfig); 7] {
    [
        ("paper", RsepssConfig::default()),
        ("segments", RsepssConfig::segment_aware()),
        ("spread", RsepssConfig::spreading()),
        ("segspread", RsepssConfig::segments_spread()),
        ("unguarded", RsepssConfig::unguarded()),
        ("hold", RsepssConfig::final_holding_guard()),
        ("unseen-free", RsepssConfig::unseen_free()),
    ]
}

/// The obstacle-geometry ablations of every safe flow method: (suffix, geometry).
const GEOMETRY_VARIANTS: [(&str, Geometry); 2] = [("points", Geometry::Points), ("capsules", Geometry::Capsules)];

/// A safe flow method: the adapter network, 12 steps, the fixed temperature, `safety` measured
/// against `geometry`.
fn safe_flow(safety: Safety, geometry: Geometry) -> Method {
    Method::flow(Network::Adapter, SamplerConfig { steps: 12, safety, geometry, noise_scale: NOISE_SCALE, candidates: 1 })
}

/// `base`'s safety layer with RSEPSS settings `rsepss` (the CBF baselines have their own).
fn safety_of(base: &str, rsepss: RsepssConfig) -> Safety {
    match base {
        "ours" => Safety::Embedded(rsepss),
        "flow-posthoc" => Safety::PostHoc(rsepss),
        "safeflow" => Safety::SafeFlow(CbfConfig::default()),
        _ => Safety::SafeFlowMatcher(CbfConfig::default()),
    }
}

/// Every preset, in the order `companion method` lists them.
fn presets() -> Vec<(String, Method)> {
    let mut v: Vec<(String, Method)> = crate::planners::NAMES.iter().map(|n| (n.to_string(), Method::plain(n))).collect();
    for n in [Network::Base, Network::Adapter, Network::Vpred] {
        v.push((n.weights_name().to_string(), Method::flow(n, SamplerConfig::default())));
    }
    for base in SAFE_FLOW_BASES {
        v.push((base.to_string(), safe_flow(safety_of(base, RsepssConfig::ours()), Geometry::default())));
        for (suffix, g) in GEOMETRY_VARIANTS {
            v.push((format!("{base}-{suffix}"), safe_flow(safety_of(base, RsepssConfig::ours()), g)));
        }
    }
    for base in &SAFE_FLOW_BASES[..2] {
        for (suffix, r) in rsepss_variants() {
            v.push((format!("{base}-{suffix}"), safe_flow(safety_of(base, r), Geometry::default())));
        }
    }
    v
}

impl Method {
    /// A hand-designed planner of [`crate::planners`].
    pub fn plain(planner: &str) -> Method {
        Method { planner: planner.to_string(), network: None, steps: None, noise_scale: None, candidates: None, geometry: None, safety: None, shaping: None }
    }

    /// A flow network sampled with `sampler`.
    pub fn flow(network: Network, sampler: SamplerConfig) -> Method {
        Method {
            planner: FLOW.to_string(),
            network: Some(network),
            steps: Some(sampler.steps),
            noise_scale: Some(sampler.noise_scale),
            candidates: (sampler.candidates != 1).then_some(sampler.candidates),
            geometry: Some(sampler.geometry),
            safety: Some(sampler.safety),
            shaping: None,
        }
    }

    /// Every preset name, in the order `companion method` lists them.
    pub fn preset_names() -> Vec<String> {
        presets().into_iter().map(|(n, _)| n).collect()
    }

    /// The method a preset name stands for:
    /// - `direct-chase`, `follow-prior`, `future-mpc` (every name in [`crate::planners::NAMES`]): the
    ///   hand-designed planners;
    /// - `flow-base`, `flow-adapter`, `flow-vpred`: a network sampled without a safety layer;
    /// - `ours` (RSEPSS embedded in every sampling step, [`RsepssConfig::ours`]), `flow-posthoc`
    ///   (the same RSEPSS once after sampling), `safeflow`, `safeflowmatcher`: the adapter network
    ///   with that safety layer, measured against the covering cylinders;
    /// - `<safe flow>-points` / `-capsules`: against the raw samples / capsule tiles;
    /// - `ours-` / `flow-posthoc-` `paper` (the paper's point-only RSEPSS), `segments`, `spread`,
    ///   `segspread` (one or two of our extensions), `unguarded` (all but the prefix guard), `hold`
    ///   (the guard on the final trajectory only, holding instead of turning), `unseen-free` (unseen
    ///   space counted free: obstacles only).
    pub fn preset(name: &str) -> Option<Method> {
        presets().into_iter().find(|(n, _)| n == name).map(|(_, m)| m)
    }

    /// Parse and check a method file.
    pub fn from_toml(text: &str) -> Result<Method, String> {
        let m: Method = toml::from_str(text).map_err(|e| e.to_string())?;
        m.validate()?;
        Ok(m)
    }

    /// The method as TOML (a file [`Method::from_toml`] reads back unchanged).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Refuse settings that do not apply or are out of range, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(s) = &self.shaping {
            s.validate().map_err(|(f, e)| format!("`shaping.{f}` {e}"))?;
        }
        if self.planner != FLOW {
            if !crate::planners::NAMES.contains(&self.planner.as_str()) {
                return Err(format!("`planner` must be `{FLOW}` or one of {}, got `{}`", crate::planners::NAMES.join(", "), self.planner));
            }
            for (set, field) in [(self.network.is_some(), "network"), (self.steps.is_some(), "steps"), (self.noise_scale.is_some(), "noise_scale"), (self.candidates.is_some(), "candidates"), (self.geometry.is_some(), "geometry"), (self.safety.is_some(), "safety")] {
                if set {
                    return Err(format!("`{field}` applies to flow methods only (planner = \"flow\")"));
                }
            }
            return Ok(());
        }
        if self.network.is_none() {
            return Err("`network` is required for a flow method (base, adapter or vpred)".into());
        }
        if self.steps == Some(0) {
            return Err("`steps` must be >= 1".into());
        }
        if let Some(c) = self.candidates {
            if !(1..=MAX_CANDIDATES).contains(&c) {
                return Err(format!("`candidates` must be in 1..={MAX_CANDIDATES}, got {c}"));
            }
        }
        if let Some(s) = self.noise_scale {
            if !(s.is_finite() && s >= 0.0) {
                return Err(format!("`noise_scale` must be a finite number >= 0, got {s}"));
            }
        }
        match self.safety {
            Some(Safety::Embedded(r) | Safety::PostHoc(r)) => r.validate().map_err(|(f, e)| format!("`safety.{f}` {e}")),
            Some(Safety::SafeFlow(c) | Safety::SafeFlowMatcher(c)) => c.validate().map_err(|(f, e)| format!("`safety.{f}` {e}")),
            _ => Ok(()),
        }
    }

    /// The sampler of a flow method (defaults: 12 steps, [`NOISE_SCALE`], cylinders, no safety
    /// layer); `None` for the other planners.
    pub fn sampler(&self) -> Option<SamplerConfig> {
        (self.planner == FLOW).then(|| {
            let d = SamplerConfig::default();
            SamplerConfig {
                steps: self.steps.unwrap_or(d.steps),
                safety: self.safety.unwrap_or(d.safety),
                geometry: self.geometry.unwrap_or(d.geometry),
                noise_scale: self.noise_scale.unwrap_or(d.noise_scale),
                candidates: self.candidates.unwrap_or(d.candidates),
            }
        })
    }

    /// The same method sampling at initial-noise temperature `scale` (flow methods; the others are
    /// returned unchanged).
    pub fn with_noise_scale(mut self, scale: f32) -> Method {
        if self.planner == FLOW {
            self.noise_scale = Some(scale);
        }
        self
    }

    /// The geometry and clearance its safety layer enforces (what `bench --contacts` diagnoses
    /// against): RSEPSS / CBF d_safe for safe flow methods, the fitted cylinders + Future-MPC's d_safe,
    /// else the default geometry and the paper's RSEPSS d_safe.
    pub fn safety_model(&self) -> (Geometry, f32) {
        let sampler = self.sampler();
        match sampler.map(|s| (s.safety, s.geometry)) {
            Some((Safety::Embedded(r) | Safety::PostHoc(r), g)) => (g, r.d_safe),
            Some((Safety::SafeFlow(c) | Safety::SafeFlowMatcher(c), g)) => (g, c.d_safe),
            _ if self.planner == "future-mpc" => (Geometry::Cylinders, crate::planners::future_mpc::FutureMpc::default().d_safe),
            _ => (Geometry::default(), RsepssConfig::default().d_safe),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_builds_and_round_trips_through_toml() {
        let names = Method::preset_names();
        assert_eq!(names.len(), 6 + 4 * 3 + 2 * 7, "{names:?}");
        for n in &names {
            let m = Method::preset(n).unwrap_or_else(|| panic!("preset `{n}`"));
            m.validate().unwrap_or_else(|e| panic!("preset `{n}`: {e}"));
            let text = m.to_toml();
            assert_eq!(Method::from_toml(&text).unwrap_or_else(|e| panic!("`{n}`: {e}\n{text}")), m, "`{n}`");
        }
        let mut unique = names.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), names.len());
    }

    #[test]
    fn presets_mean_what_their_names_say() {
        let ours = Method::preset("ours").unwrap().sampler().unwrap();
        assert_eq!(ours.safety, Safety::Embedded(RsepssConfig::ours()));
        assert_eq!((ours.steps, ours.geometry, ours.noise_scale), (12, Geometry::Cylinders, NOISE_SCALE));
        assert_eq!(Method::preset("flow-posthoc-paper").unwrap().sampler().unwrap().safety, Safety::PostHoc(RsepssConfig::default()));
        assert_eq!(Method::preset("safeflow-capsules").unwrap().sampler().unwrap().geometry, Geometry::Capsules);
        assert_eq!(Method::preset("ours-hold").unwrap().sampler().unwrap().safety, Safety::Embedded(RsepssConfig::final_holding_guard()));
        assert_eq!(Method::preset("ours-unseen-free").unwrap().sampler().unwrap().safety, Safety::Embedded(RsepssConfig { unseen_margin: None, ..RsepssConfig::ours() }));
        assert_eq!(Method::preset("flow-vpred").unwrap().network, Some(Network::Vpred));
        assert_eq!(Method::preset("flow-vpred").unwrap().sampler().unwrap().safety, Safety::None);
        assert_eq!(Method::preset("future-mpc").unwrap().sampler(), None);
        for bad in ["ours-", "ours-bogus", "safeflow-paper", "ours-paper-points", "flow", "oursx", "ours-points-points"] {
            assert!(Method::preset(bad).is_none(), "`{bad}` should not be a preset");
        }
    }

    #[test]
    fn the_shipped_method_file_is_the_preset() {
        let file = Method::from_toml(include_str!("../../../mission_configs/methods/ours.toml")).unwrap();
        assert_eq!(file, Method::preset("ours").unwrap());
    }

    const FLOWN: &str = "[shaping]\nclearance_margin_m = 0.2\nrepair_max_step = false\nreplan_from_plan_within_m = 1.0\nsmooth_iterations = 250\nsmooth_max_shift_m = 0.8\nease_in_steps = 0\ntrail_guide = false\n";

    #[test]
    fn a_method_with_shaping_round_trips() {
        let m = Method { shaping: Some(FlightShaping::default()), ..Method::preset("ours").unwrap() };
        assert_eq!(Method::from_toml(&m.to_toml()).unwrap(), m);
        let mpc = Method::from_toml(&format!("planner = \"future-mpc\"\n{FLOWN}")).unwrap();
        assert_eq!(mpc.shaping, Some(FlightShaping::default()));
    }

    #[test]
    fn a_method_file_is_strict_and_names_the_field() {
        let ok = "planner = \"flow\"\nnetwork = \"adapter\"\n[safety]\nkind = \"embedded\"\nsegments = true\n";
        let m = Method::from_toml(ok).unwrap();
        assert_eq!(m.sampler().unwrap().safety, Safety::Embedded(RsepssConfig { segments: true, ..RsepssConfig::default() }));
        for (text, needle) in [
            ("planner = \"flow\"\nnetwork = \"adapter\"\nstpes = 3\n", "stpes"),
            ("planner = \"future-mpc\"\nnetwork = \"adapter\"\n", "network"),
            ("planner = \"flow\"\n", "network"),
            ("planner = \"flow\"\nnetwork = \"adapter\"\nsteps = 0\n", "steps"),
            ("planner = \"flow\"\nnetwork = \"adapter\"\nnoise_scale = -1.0\n", "noise_scale"),
            ("planner = \"flow\"\nnetwork = \"adapter\"\ncandidates = 0\n", "candidates"),
            ("planner = \"future-mpc\"\ncandidates = 4\n", "candidates"),
            ("planner = \"flow\"\nnetwork = \"adapter\"\n[safety]\nkind = \"embedded\"\nd_safe = -0.1\n", "d_safe"),
            ("planner = \"flow\"\nnetwork = \"adapter\"\n[safety]\nkind = \"embedded\"\nd_saef = 0.5\n", "d_saef"),
            ("planner = \"flow\"\nnetwork = \"adapter\"\n[safety]\nkind = \"magic\"\n", "magic"),
            ("planner = \"teleport\"\n", "teleport"),
            ("planner = \"future-mpc\"\n[shaping]\nclearance_margin_m = 0.2\n", "missing field"),
            (format!("planner = \"future-mpc\"\n{}", FLOWN.replace("ease_in_steps = 0", "ease_in_steps = 40")).as_str(), "shaping.ease_in_steps"),
            (format!("planner = \"future-mpc\"\n{}", FLOWN.replace("trail_guide = false", "trail_guide = false\nsmoth = 1")).as_str(), "smoth"),
        ] {
            let e = Method::from_toml(text).unwrap_err();
            assert!(e.contains(needle), "{text:?}: {e}");
        }
    }
}
