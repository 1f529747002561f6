//! `companion train planner|adapter --config FILE`: train the flow planner (base x-pred or v-pred)
//! or the gated future adapter (base frozen) with the loop in `fafp_flow_net::train`.
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use fafp_flow_net::train::{self, EpochRecord, Progress, Stage, TrainConfig};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum TrainStage {
    /// Target predictor (companion/predictor-net).
    Predictor,
    /// Flow planner: `variant` base (x-pred, pooled futures) or vpred.
    Planner,
    /// Gated future adapter on the frozen base planner.
    Adapter,
}

#[derive(Args)]
pub struct TrainArgs {
    pub stage: TrainStage,
    /// Training config (JSON), e.g. configs/train/flow_base.json.
    #[arg(long)]
    pub config: PathBuf,
}

/// Progress bar on a terminal; a text line every 50 steps otherwise (logs).
struct Bar(Option<ProgressBar>, u64, f64);

impl Progress for Bar {
    fn start(&mut self, total: u64, msg: &str) {
        let b = ProgressBar::new(total);
        b.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {elapsed} (eta {eta}) {msg}").unwrap_or_else(|_| ProgressStyle::default_bar()));
        b.set_message(msg.to_string());
        self.0 = Some(b);
    }
    fn step(&mut self, loss: f32) {
        self.1 += 1;
        self.2 += loss as f64;
        if let Some(b) = &self.0 {
            b.inc(1);
            b.set_message(format!("loss {loss:.4}"));
            if b.is_hidden() && self.1 % 50 == 0 {
                eprintln!("step {} / {}  mean loss (last 50) {:.4}  {:.0} s", b.position(), b.length().unwrap_or(0), self.2 / 50.0, b.elapsed().as_secs_f64());
            }
        }
        if self.1 % 50 == 0 {
            self.2 = 0.0;
        }
    }
    fn epoch(&mut self, e: &EpochRecord) {
        self.log(&format!("epoch {:>3}: train {:.4}  val {:.4}{}  ({:.0} s)", e.epoch, e.train_loss, e.val_loss, if e.selected { "  *selected" } else { "" }, e.wall_s));
    }
    fn log(&mut self, msg: &str) {
        match &self.0 {
            Some(b) if !b.is_hidden() => b.println(msg),
            _ => eprintln!("{msg}"),
        }
    }
}

pub fn run(a: TrainArgs) -> Result<()> {
    let stage = match a.stage {
        TrainStage::Planner => Stage::Planner,
        TrainStage::Adapter => Stage::Adapter,
        // predictor stage: wired by companion/predictor-net.
        TrainStage::Predictor => bail!("the predictor trains with `companion train-predictor` (companion/predictor-net)"),
    };
    let tc = TrainConfig::from_file(&a.config)?;
    let mut bar = Bar(None, 0, 0.0);
    let predictor = crate::registry::make_predictor_named(&tc.predictor).with_context(|| format!("{}: predictor", a.config.display()))?;
    let report = train::run(&tc, stage, predictor.as_ref(), &mut bar).with_context(|| format!("training with {}", a.config.display()))?;
    if let Some(b) = &bar.0 {
        b.finish_and_clear();
    }
    let text = serde_json::to_string_pretty(&report)?;
    let rp = tc.checkpoint_dir.join("report.json");
    std::fs::write(&rp, &text).with_context(|| format!("writing {}", rp.display()))?;
    println!("{text}");
    Ok(())
}
