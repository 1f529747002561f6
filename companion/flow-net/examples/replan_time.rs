//! Median replan time of each `flow-*` planner on real expert states (one core when run with
//! `RAYON_NUM_THREADS=1 taskset -c 0`). Also prints the mean waypoint error to the expert.
//! `cargo run --release -p fafp-flow-net --example replan_time -- out/expert 60`
use fafp_types::ego::EgoFrame;
use fafp_expert::episode::ExpertRecord;
use fafp_plan::predictor::ConstantVelocityPredictor;
use fafp_types::planner::{Planner, PlannerInput};
use fafp_types::vehicle::{Limits, UavState};
use fafp_types::predictor::{Predictor, PredictorInput};
use fafp_types::Vec3;
use fafp_flow_net::planner::{weights_dir, FlowPlanner, PLANNER_NAMES};
use std::io::BufRead;

fn v(a: &[f32; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).map(String::as_str).unwrap_or("out/expert"));
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(60);
    let split: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("split.json"))?)?;
    let mut recs: Vec<ExpertRecord> = vec![];
    for id in split["test"].as_array().ok_or("no test split")? {
        let f = std::fs::File::open(
            dir.join("scenes")
                .join(format!("{}.jsonl", id.as_str().unwrap_or(""))),
        )?;
        for line in std::io::BufReader::new(f).lines() {
            let r: ExpertRecord = serde_json::from_str(&line?)?;
            if r.success && r.expert.len() == 64 && r.replan % 10 == 3 {
                recs.push(r);
            }
        }
        if recs.len() >= n {
            break;
        }
    }
    recs.truncate(n);
    let pred = ConstantVelocityPredictor::default();
    println!(
        "{} test-split records, threads={}",
        recs.len(),
        candle_core::utils::get_num_threads()
    );
    for name in PLANNER_NAMES {
        let mut p = FlowPlanner::load(name, &weights_dir())?;
        let (mut times, mut err, mut err_fde) = (vec![], 0f64, 0f64);
        for r in &recs {
            let hist: Vec<Vec3> = r.target_history.iter().map(v).collect();
            let obs: Vec<Vec3> = r.obstacles.iter().map(v).collect();
            let uav = UavState {
                position: v(&r.uav_state.position),
                velocity: v(&r.uav_state.velocity),
                acceleration: v(&r.uav_state.acceleration),
            };
            let fut = pred.predict(&PredictorInput {
                target_history: &hist,
                obstacles: &obs,
                uav,
                dt: r.dt,
                horizon: 64,
                k: 4,
            })?;
            let l = &r.limits;
            let input = PlannerInput {
                frame: EgoFrame::new(v(&r.frame.origin), r.frame.yaw),
                uav,
                target_history: &hist,
                obstacles: &obs,
                views: &[],
                futures: &fut,
                dt: r.dt,
                horizon: 64,
                k_exec: 4,
                limits: Limits {
                    max_speed: l.max_speed,
                    max_accel: l.max_accel,
                    z_min: l.z_min,
                    z_max: l.z_max,
                    altitude: l.altitude,
                },
                replan_index: r.replan,
                noise_seed: 1234,
            };
            let t0 = std::time::Instant::now();
            let plan = p.plan(&input)?;
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            err += plan
                .iter()
                .zip(&r.expert)
                .map(|(a, b)| (a - v(b)).norm() as f64)
                .sum::<f64>()
                / 64.0;
            err_fde += (plan[63] - v(&r.expert[63])).norm() as f64;
        }
        times.sort_by(|a, b| a.total_cmp(b));
        let k = times.len().max(1);
        println!(
            "{name:<13} replan median {:.2} ms  p90 {:.2} ms  | mean |plan − expert| {:.3} m, final {:.3} m",
            times[k / 2], times[(k * 9 / 10).min(k - 1)], err / k as f64, err_fde / k as f64
        );
    }
    Ok(())
}
