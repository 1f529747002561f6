//! `companion method`: the method presets, and any method as the TOML a method file holds.
use crate::{registry, run_cmd};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct MethodArgs {
    /// A preset name (e.g. `ours`) or a method file (*.toml) to print as TOML; without it, list the
    /// presets (with --flown: the config's own planner). `companion bench --methods` and
    /// `companion run --planner` take the same names and files.
    pub name: Option<String>,
    /// Print the whole method `companion run` flies: the method with its `[shaping]`, from the method
    /// file or else from the config's `[planning]`. `companion bench --methods FILE` runs such a file
    /// exactly as it flies.
    #[arg(long)]
    pub flown: bool,
    /// With --flown: the companion config (default: the built-in defaults, which
    /// mission_configs/companion.toml writes out).
    #[arg(long, requires = "flown")]
    pub config: Option<PathBuf>,
}

pub fn run(a: MethodArgs) -> Result<()> {
    if a.flown {
        let mut cfg = run_cmd::load_config(a.config.as_ref())?;
        if let Some(n) = a.name {
            cfg.planner = n;
        }
        print!("{}", registry::flown_method(&mut cfg)?.to_toml());
        return Ok(());
    }
    match a.name {
        None => {
            for n in fafp_plan::method::Method::preset_names() {
                println!("{n}");
            }
        }
        Some(n) => print!("{}", registry::method(&n)?.to_toml()),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// mission_configs/methods/ours_flown.toml is what `companion run` flies with the shipped config
    /// (`companion method --flown --config mission_configs/companion.toml`).
    #[test]
    fn the_shipped_flown_method_file_is_what_run_flies() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
        let mut cfg = run_cmd::load_config(Some(&PathBuf::from(format!("{root}/mission_configs/companion.toml")))).unwrap();
        let flown = registry::flown_method(&mut cfg).unwrap();
        let file = fafp_plan::method::Method::from_toml(include_str!("../../../mission_configs/methods/ours_flown.toml")).unwrap();
        assert_eq!(file, flown);
        // Flying the file with the same config changes nothing.
        let mut again = run_cmd::load_config(Some(&PathBuf::from(format!("{root}/mission_configs/companion.toml")))).unwrap();
        again.planner = format!("{root}/mission_configs/methods/ours_flown.toml");
        assert_eq!(registry::flown_method(&mut again).unwrap(), flown);
        assert_eq!(again.planning, cfg.planning);
    }

    #[test]
    fn a_method_file_and_the_config_may_not_both_shape() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
        let mut cfg = fafp_runtime::config::CompanionConfig::default();
        cfg.planning.smooth_iterations = 10;
        cfg.planner = format!("{root}/mission_configs/methods/ours_flown.toml");
        let e = format!("{:#}", registry::flown_method(&mut cfg).unwrap_err());
        assert!(e.contains("planning") && e.contains("keep one"), "{e}");
    }
}
