//! `companion plot`: the paper's qualitative top view of one episode — obstacles, the target path,
//! each method's executed path, collisions marked — as PNG.
use crate::clock::WallClock;
use crate::missions;
use crate::registry;
use anyhow::{anyhow, Context, Result};
use clap::Args;
use fafp_bench::geometry::Obstacle;
use fafp_bench::metrics::episode_metrics;
use fafp_bench::mission::Mission;
use fafp_bench::rollout::{run_episode, EpisodeContext, EpisodeResult, RolloutOptions};
use fafp_bench::scene::{generate_episode, Scene};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct PlotArgs {
    /// Mission TOML file.
    #[arg(long)]
    pub mission: PathBuf,
    /// Effective episode index K.
    #[arg(long)]
    pub episode: usize,
    /// Comma-separated methods to roll out and draw (preset names or method files).
    #[arg(long, value_delimiter = ',', default_value = "direct-chase,future-mpc")]
    pub methods: Vec<String>,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Also draw every replan's full planned trajectory (thin).
    #[arg(long)]
    pub show_plans: bool,
}

const COLORS: [RGBColor; 6] = [RGBColor(31, 119, 180), RGBColor(255, 127, 14), RGBColor(44, 160, 44), RGBColor(148, 103, 189), RGBColor(140, 86, 75), RGBColor(227, 119, 194)];

pub fn run(a: PlotArgs) -> Result<()> {
    let m = missions::load_file(&a.mission)?;
    plot_mission(&m, a.episode, &a.methods, &a.out, a.show_plans)
}

/// Roll out `methods` on one episode of `m` and draw them (PNG at `out`).
pub fn plot_mission(m: &Mission, episode: usize, methods: &[String], out: &Path, show_plans: bool) -> Result<()> {
    let scene = generate_episode(m, episode)?;
    let ctx = EpisodeContext::new(&scene);
    let predictor = registry::make_predictor_named(registry::DEFAULT_PREDICTOR)?;
    let mut runs = vec![];
    for name in methods {
        let mut p = registry::make_planner(name)?;
        let res = run_episode(&ctx, m, p.as_mut(), predictor.as_ref(), &WallClock::new(), RolloutOptions { record_plans: show_plans, ..Default::default() });
        let met = episode_metrics(&res, m.rollout.dt, m.rollout.track_tolerance);
        runs.push((format!("{name}: ADE {:.2} CR {:.3} STT@8 {:.2}", met.ade, met.cr, met.stt), res));
    }
    draw(&scene, &runs, out, &format!("{} episode {}", m.name, episode))?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// Draw a top view; `runs` = (legend label, executed episode).
pub fn draw(scene: &Scene, runs: &[(String, EpisodeResult)], out: &Path, title: &str) -> Result<()> {
    // View: the part of the arena the episode visits, with a margin.
    let mut pts: Vec<(f32, f32)> = scene.target.positions.iter().map(|p| (p[0], p[1])).collect();
    for (_, r) in runs {
        pts.extend(r.states.iter().map(|p| (p.x, p.y)));
    }
    let t_end = scene.target.index_at((scene.rollout.replans * scene.rollout.k_exec) as f32 * scene.dt);
    let visited: Vec<(f32, f32)> = scene.target.positions[..=t_end].iter().map(|p| (p[0], p[1])).chain(runs.iter().flat_map(|(_, r)| r.states.iter().map(|p| (p.x, p.y)))).collect();
    let (x0, x1) = visited.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |a, p| (a.0.min(p.0), a.1.max(p.0)));
    let (y0, y1) = visited.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |a, p| (a.0.min(p.1), a.1.max(p.1)));
    let (x0, x1, y0, y1) = (x0 - 4.0, x1 + 4.0, y0 - 4.0, y1 + 4.0);
    let w = 1600u32;
    let h = ((w as f32 - 80.0) * (y1 - y0) / (x1 - x0) + 160.0).clamp(400.0, 1400.0) as u32;
    let root = BitMapBackend::new(out, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| anyhow!("{e}"))?;
    chart.configure_mesh().x_desc("x east (m)").y_desc("y north (m)").light_line_style(WHITE.mix(0.0)).draw().map_err(|e| anyhow!("{e}"))?;
    let grey = RGBColor(110, 110, 110);
    for o in &scene.obstacles {
        let f = o.footprint();
        if f[2] < x0 || f[0] > x1 || f[3] < y0 || f[1] > y1 {
            continue;
        }
        match *o {
            Obstacle::Cylinder { center, radius, .. } => {
                chart.draw_series(std::iter::once(Polygon::new(circle(center[0], center[1], radius), grey.filled()))).map_err(|e| anyhow!("{e}"))?;
            }
            Obstacle::Sphere { center, radius } => {
                chart.draw_series(std::iter::once(Polygon::new(circle(center[0], center[1], radius), RGBColor(160, 160, 200).filled()))).map_err(|e| anyhow!("{e}"))?;
            }
            Obstacle::Box { center, half_extents, yaw } => {
                let (s, c) = yaw.sin_cos();
                let corners: Vec<(f32, f32)> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .iter()
                    .map(|(u, v)| {
                        let (lx, ly) = (u * half_extents[0], v * half_extents[1]);
                        (center[0] + c * lx - s * ly, center[1] + s * lx + c * ly)
                    })
                    .collect();
                chart.draw_series(std::iter::once(Polygon::new(corners, grey.filled()))).map_err(|e| anyhow!("{e}"))?;
            }
        }
    }
    let target: Vec<(f32, f32)> = scene.target.positions[..=t_end].iter().map(|p| (p[0], p[1])).collect();
    chart
        .draw_series(LineSeries::new(target, ShapeStyle::from(&BLACK).stroke_width(3)))
        .map_err(|e| anyhow!("{e}"))?
        .label("target (t ≤ episode end)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(3)));
    for (i, (label, r)) in runs.iter().enumerate() {
        let col = COLORS[i % COLORS.len()];
        for plan in &r.plans {
            chart.draw_series(LineSeries::new(plan.iter().map(|p| (p.x, p.y)), col.mix(0.25))).map_err(|e| anyhow!("{e}"))?;
        }
        let path: Vec<(f32, f32)> = std::iter::once((r.start.x, r.start.y)).chain(r.states.iter().map(|p| (p.x, p.y))).collect();
        chart
            .draw_series(LineSeries::new(path, ShapeStyle::from(&col).stroke_width(2)))
            .map_err(|e| anyhow!("{e}"))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
        let hits = r.states.iter().zip(&r.collisions).filter(|(_, c)| **c).map(|(p, _)| Cross::new((p.x, p.y), 6, RED.stroke_width(2)));
        chart.draw_series(hits).map_err(|e| anyhow!("{e}"))?;
    }
    let s = scene.uav_start.position;
    chart.draw_series(std::iter::once(Circle::new((s[0], s[1]), 6, BLUE.filled()))).map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

fn circle(cx: f32, cy: f32, r: f32) -> Vec<(f32, f32)> {
    (0..24).map(|k| {
        let a = std::f32::consts::TAU * k as f32 / 24.0;
        (cx + r * a.cos(), cy + r * a.sin())
    }).collect()
}
