//! `companion method`: the method presets, and any method as the TOML a method file holds.
use crate::registry;
use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct MethodArgs {
    /// A preset name (e.g. `ours`) or a method file (*.toml) to print as TOML; without it, list the
    /// presets. `companion bench --methods` and `companion run --planner` take the same names and files.
    pub name: Option<String>,
}

pub fn run(a: MethodArgs) -> Result<()> {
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
