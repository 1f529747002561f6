//! The training scene pool and its split.
//!
//! Pool: candidates of the ID forest missions generated with `TRAIN_EPISODE_SEED` instead of the
//! benchmark's episode seed (123), so no training scene is a benchmark episode. Scene k of a pool of
//! N is candidate k / n_missions of mission k mod n_missions (round robin, so every density is
//! equally represented); a candidate whose target route fails is skipped and produces no scene.
//! Split: scene ids shuffled with `SPLIT_SEED` and cut 80/10/10 into train/val/test.
use crate::error::{CoreError, Result};
use crate::mission::Mission;
use crate::rng::Rng;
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

/// One pool entry: which mission (index) and candidate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PoolEntry {
    pub id: String,
    pub mission: usize,
    pub candidate: usize,
}

/// The first `n` pool entries over `missions` (already re-seeded), round robin.
pub fn pool(missions: &[Mission], n: usize) -> Vec<PoolEntry> {
    if missions.is_empty() {
        return vec![];
    }
    (0..n)
        .map(|k| {
            let (mi, c) = (k % missions.len(), k / missions.len());
            PoolEntry { id: scene_id(&missions[mi].name, missions[mi].episode_seed, c), mission: mi, candidate: c }
        })
        .collect()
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
    fn benchmark_seed_is_refused_and_pool_is_round_robin() {
        let m = Mission::from_toml(crate::mission::tests::MIN).unwrap();
        assert!(training_mission(&m, m.episode_seed).is_err());
        let t = training_mission(&m, TRAIN_EPISODE_SEED).unwrap();
        assert_eq!(t.episode_seed, TRAIN_EPISODE_SEED);
        let mut m2 = t.clone();
        m2.name = "other".into();
        let p = pool(&[t, m2], 5);
        assert_eq!(p.iter().map(|e| (e.mission, e.candidate)).collect::<Vec<_>>(), vec![(0, 0), (1, 0), (0, 1), (1, 1), (0, 2)]);
        assert_eq!(p[3].id, "other-s0-c00001");
    }
}
