//! `companion scene`: export one episode so other tools use exactly the benchmark's scene.
use crate::missions;
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct SceneArgs {
    /// Mission TOML file (strict: unknown keys are an error).
    #[arg(long)]
    pub mission: PathBuf,
    /// Effective episode index K (0-based; skipped generator candidates do not count).
    #[arg(long)]
    pub episode: usize,
    /// Output JSON path (schema fafp.scene.v1, docs/INTERFACES.md).
    #[arg(long)]
    pub out: PathBuf,
    /// Override the mission's episode seed.
    #[arg(long)]
    pub seed: Option<u64>,
}

pub fn run(a: SceneArgs) -> Result<()> {
    let mut m = missions::load_file(&a.mission)?;
    if let Some(s) = a.seed {
        m.episode_seed = s;
    }
    let scene = fafp_bench::scene::generate_episode(&m, a.episode)?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let f = std::fs::File::create(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    serde_json::to_writer(std::io::BufWriter::new(f), &scene)?;
    eprintln!(
        "wrote {} ({} obstacles, {} surface points, target {} samples, candidate {})",
        a.out.display(),
        scene.obstacles.len(),
        scene.surface_points.len(),
        scene.target.positions.len(),
        scene.candidate
    );
    Ok(())
}
