//! The training scene pool and its split.
//!
//! Pool: scenes of the ID forest missions generated with `TRAIN_EPISODE_SEED` instead of the
//! benchmark's episode seed (123), so no training scene is a benchmark episode. A pool of N takes
//! the first N/3 effective candidates of each mission (every density equally represented); a
//! candidate whose target route fails is skipped exactly as the benchmark generator skips it.
//! Split: scene ids shuffled with `SPLIT_SEED` and cut 80/10/10 into train/val/test.
use fafp_types::error::{CoreError, Result};
use fafp_bench::mission::Mission;
use fafp_types::rng::Rng;
use fafp_bench::scene::generate_candidate;
use serde::{Deserialize, Serialize};

pub const TRAIN_EPISODE_SEED: u64 = 0;
pub const SPLIT_SEED: u64 = 0;

/// The mission with its episode seed replaced by `seed`; refuses the benchmark's own seed.
pub fn training_mission(m: &Mission, seed: u64) -> Result<Mission> {
    if seed == m.episode_seed {
        return Err(CoreError::InvalidInput(format!(
            "training episode seed {seed} equals mission `{}`'s benchmark episode seed: expert data must not use benchmark episodes",
            m.name
        )));
    }
    let mut t = m.clone();
    t.episode_seed = seed;
    Ok(t)
}

/// Stable scene id: mission, training seed and generator candidate.
pub fn scene_id(mission: &str, seed: u64, candidate: usize) -> String {
    format!("{mission}-s{seed}-c{candidate:05}")
}

/// Scenes mission `index` of `missions` contributes to a pool of `n` (even split, remainder to the
/// first missions).
pub fn mission_quota(n: usize, missions: usize, index: usize) -> usize {
    if missions == 0 {
        return 0;
    }
    n / missions + usize::from(index < n % missions)
}

/// The first `need` effective candidates of `m` (candidate index, in order) and the skipped ones
/// before them with their reasons. `known(c)` says a candidate is already known to be effective
/// (e.g. its data file exists), which saves regenerating it.
pub fn first_effective(m: &Mission, need: usize, known: impl Fn(usize) -> bool) -> Result<(Vec<usize>, Vec<(usize, String)>)> {
    let (mut found, mut skipped) = (vec![], vec![]);
    let mut c = 0usize;
    while found.len() < need {
        if c >= m.max_candidates.max(need) * 20 {
            return Err(CoreError::TargetPath(format!("mission `{}`: only {} of {need} scenes after {c} candidates", m.name, found.len())));
        }
        if known(c) {
            found.push(c);
        } else {
            match generate_candidate(m, c) {
                Ok(_) => found.push(c),
                Err(e) => skipped.push((c, e.to_string())),
            }
        }
        c += 1;
    }
    Ok((found, skipped))
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Split {
    pub seed: u64,
    pub train: Vec<String>,
    pub val: Vec<String>,
    pub test: Vec<String>,
}

/// Shuffle the (sorted) ids with `seed` and cut 80/10/10; each part is returned sorted.
pub fn split_scenes(ids: &[String], seed: u64) -> Split {
    let mut v: Vec<String> = ids.to_vec();
    v.sort();
    v.dedup();
    let mut rng = Rng::new(seed);
    for i in (1..v.len()).rev() {
        let j = rng.below(i + 1);
        v.swap(i, j);
    }
    let n = v.len();
    let n_train = (0.8 * n as f64).round() as usize;
    let n_val = ((0.1 * n as f64).round() as usize).min(n - n_train);
    let mut train = v[..n_train].to_vec();
    let mut val = v[n_train..n_train + n_val].to_vec();
    let mut test = v[n_train + n_val..].to_vec();
    train.sort();
    val.sort();
    test.sort();
    Split { seed, train, val, test }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_is_80_10_10_disjoint_and_deterministic() {
        let ids: Vec<String> = (0..300).map(|c| scene_id("m", 0, c)).collect();
        let a = split_scenes(&ids, SPLIT_SEED);
        assert_eq!((a.train.len(), a.val.len(), a.test.len()), (240, 30, 30));
        let mut all: Vec<&String> = a.train.iter().chain(&a.val).chain(&a.test).collect();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), 300);
        let mut rev = ids.clone();
        rev.reverse();
        assert_eq!(split_scenes(&rev, SPLIT_SEED), a, "input order does not matter");
        assert_ne!(split_scenes(&ids, 1).train, a.train);
    }

    #[test]
    fn benchmark_seed_is_refused_and_quotas_add_up() {
        let m = Mission::from_toml(fafp_bench::mission::MINIMAL).unwrap();
        assert!(training_mission(&m, m.episode_seed).is_err());
        let t = training_mission(&m, TRAIN_EPISODE_SEED).unwrap();
        assert_eq!(t.episode_seed, TRAIN_EPISODE_SEED);
        assert_eq!((0..3).map(|i| mission_quota(301, 3, i)).collect::<Vec<_>>(), vec![101, 100, 100]);
        assert_eq!(scene_id("m", 0, 1), "m-s0-c00001");
        // Known-effective candidates are not regenerated.
        let (found, skipped) = first_effective(&t, 3, |_| true).unwrap();
        assert_eq!((found, skipped.len()), (vec![0, 1, 2], 0));
    }
}
