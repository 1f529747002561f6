//! Mission loading: files given on the command line, or the benchmark's missions embedded in the
//! binary (identical to mission_configs/, checked by a test) so the binary runs anywhere.
use anyhow::{bail, Context, Result};
use fafp_core::mission::Mission;
use std::path::Path;

/// (file name, contents) of the embedded benchmark missions.
pub const EMBEDDED: [(&str, &str); 7] = [
    ("id_forest_low.toml", include_str!("../../../mission_configs/id_forest_low.toml")),
    ("id_forest_medium.toml", include_str!("../../../mission_configs/id_forest_medium.toml")),
    ("id_forest_high.toml", include_str!("../../../mission_configs/id_forest_high.toml")),
    ("ood_shape.toml", include_str!("../../../mission_configs/ood_shape.toml")),
    ("ood_distribution.toml", include_str!("../../../mission_configs/ood_distribution.toml")),
    ("ood_speed.toml", include_str!("../../../mission_configs/ood_speed.toml")),
    ("ood_combined.toml", include_str!("../../../mission_configs/ood_combined.toml")),
];

pub fn parse(name: &str, text: &str) -> Result<Mission> {
    Mission::from_toml(text).with_context(|| format!("mission {name}"))
}

pub fn load_file(path: &Path) -> Result<Mission> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading mission {}", path.display()))?;
    parse(&path.display().to_string(), &text)
}

/// The embedded missions of a suite (`id`, `ood`, or `all`).
pub fn suite(name: &str) -> Result<Vec<Mission>> {
    let want = |m: &Mission| match name {
        "id" => m.split.as_str() == "id",
        "ood" => m.split.as_str() == "ood",
        "all" => true,
        _ => false,
    };
    if !matches!(name, "id" | "ood" | "all") {
        bail!("unknown suite `{name}` (expected id, ood or all)");
    }
    let mut out = vec![];
    for (f, t) in EMBEDDED {
        let m = parse(f, t)?;
        if want(&m) {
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
        for (f, t) in EMBEDDED {
            let on_disk = std::fs::read_to_string(dir.join(f)).unwrap();
            assert_eq!(on_disk, t, "{f} differs from the embedded copy");
            parse(f, t).unwrap();
        }
        assert_eq!(suite("id").unwrap().len(), 3);
        assert_eq!(suite("ood").unwrap().len(), 4);
    }
}
