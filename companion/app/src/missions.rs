//! Mission loading: files given on the command line, or the benchmark's missions embedded in the
//! binary (identical to mission_configs/, checked by a test) so the binary runs anywhere.
use anyhow::{bail, Context, Result};
use fafp_bench::mission::Mission;
use std::path::Path;

/// (file name, contents) of the embedded benchmark missions: the current benchmark (v2).
pub const EMBEDDED: [(&str, &str); 7] = [
    ("id_forest_low.toml", include_str!("../../../mission_configs/id_forest_low.toml")),
    ("id_forest_medium.toml", include_str!("../../../mission_configs/id_forest_medium.toml")),
    ("id_forest_high.toml", include_str!("../../../mission_configs/id_forest_high.toml")),
    ("ood_shape.toml", include_str!("../../../mission_configs/ood_shape.toml")),
    ("ood_distribution.toml", include_str!("../../../mission_configs/ood_distribution.toml")),
    ("ood_speed.toml", include_str!("../../../mission_configs/ood_speed.toml")),
    ("ood_combined.toml", include_str!("../../../mission_configs/ood_combined.toml")),
];

/// The first fixed benchmark (v1, mission_configs/v1/), kept so earlier figures reproduce.
pub const EMBEDDED_V1: [(&str, &str); 7] = [
    ("v1/id_forest_low.toml", include_str!("../../../mission_configs/v1/id_forest_low.toml")),
    ("v1/id_forest_medium.toml", include_str!("../../../mission_configs/v1/id_forest_medium.toml")),
    ("v1/id_forest_high.toml", include_str!("../../../mission_configs/v1/id_forest_high.toml")),
    ("v1/ood_shape.toml", include_str!("../../../mission_configs/v1/ood_shape.toml")),
    ("v1/ood_distribution.toml", include_str!("../../../mission_configs/v1/ood_distribution.toml")),
    ("v1/ood_speed.toml", include_str!("../../../mission_configs/v1/ood_speed.toml")),
    ("v1/ood_combined.toml", include_str!("../../../mission_configs/v1/ood_combined.toml")),
];

/// Suite names `bench --suite` takes besides `paper`.
pub const SUITES: [&str; 6] = ["id", "ood", "all", "v1-id", "v1-ood", "v1-all"];

pub fn parse(name: &str, text: &str) -> Result<Mission> {
    Mission::from_toml(text).with_context(|| format!("mission {name}"))
}

pub fn load_file(path: &Path) -> Result<Mission> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading mission {}", path.display()))?;
    parse(&path.display().to_string(), &text)
}

/// The embedded missions of a suite: `id`, `ood`, `all` (benchmark v2) or `v1-id`, `v1-ood`,
/// `v1-all` (benchmark v1).
pub fn suite(name: &str) -> Result<Vec<Mission>> {
    if !SUITES.contains(&name) {
        bail!("unknown suite `{name}` (expected one of {}, or paper / v1-paper)", SUITES.join(", "));
    }
    let (files, split) = match name.strip_prefix("v1-") {
        Some(split) => (&EMBEDDED_V1, split),
        None => (&EMBEDDED, name),
    };
    let mut out = vec![];
    for (f, t) in files.iter() {
        let m = parse(f, t)?;
        if split == "all" || m.split.as_str() == split {
            out.push(m);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_missions_match_the_files_and_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../mission_configs");
        for (f, t) in EMBEDDED.iter().chain(EMBEDDED_V1.iter()) {
            let on_disk = std::fs::read_to_string(dir.join(f)).unwrap();
            assert_eq!(on_disk, *t, "{f} differs from the embedded copy");
            parse(f, t).unwrap();
        }
        for (s, n) in [("id", 3), ("ood", 4), ("all", 7), ("v1-id", 3), ("v1-ood", 4), ("v1-all", 7)] {
            assert_eq!(suite(s).unwrap().len(), n, "{s}");
        }
        assert!(suite("v3-id").unwrap_err().to_string().contains("v1-id"));
    }
}
