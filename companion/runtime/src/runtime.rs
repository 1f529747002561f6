//! Wiring: opens the MAVLink link, the Zenoh session and the flight log, starts the threads, and
//! tears them down in order on stop (streamer finishes its stop sequence → loops exit → Zenoh
//! closes → log finalised).
//!
//! | thread | does |
//! |---|---|
//! | `mav-rx` | receives MAVLink, folds it into the vehicle state, logs vehicle messages |
//! | `streamer` | 20 Hz: offboard machine, commands, heartbeat, setpoints ([`crate::streamer`]) |
//! | `planning` | replans every 0.8 s or sooner ([`crate::planning_loop`]) |
//! | `monitor` | status + setpoint out over Zenoh and into the log |
//! | `mcap-log` | writes the flight log ([`crate::mcap_log`]) |
//! | zenoh's own | input callbacks → [`crate::inputs::InputStore`] |
use crate::clock::UnixClock;
use crate::config::CompanionConfig;
use crate::error::Result;
use crate::frames::Frames;
use crate::inputs::InputStore;
use crate::mavlink_link::{self, Link, RecvError};
use crate::mcap_log::{self, LogCounts, LogHandle, LogSender, Topic};
use crate::planning_loop::{self, Planning};
use crate::shared::{lock, Report, Shared};
use crate::{monitor, streamer, zenoh_io};
use fafp_types::protocol::ReplanSetup;
use fafp_types::planner::Planner;
use fafp_types::predictor::Predictor;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

pub struct Companion {
    shared: Arc<Shared>,
    session: zenoh::Session,
    subs: Vec<zenoh::pubsub::Subscriber<()>>,
    streamer: Option<JoinHandle<()>>,
    others: Vec<JoinHandle<()>>,
    log: Option<LogHandle>,
    heartbeat_timeout: f64,
}

/// What a finished run reports.
#[derive(Debug)]
pub struct RunSummary {
    pub log_counts: LogCounts,
    pub status: serde_json::Value,
}

fn spawn(name: &str, f: impl FnOnce() + Send + 'static) -> Result<JoinHandle<()>> {
    Ok(std::thread::Builder::new().name(name.into()).spawn(f)?)
}

impl Companion {
    pub fn start(cfg: CompanionConfig, setup: ReplanSetup, planner: Box<dyn Planner>, predictor: Box<dyn Predictor>) -> Result<Self> {
        let (log, log_handle): (LogSender, Option<LogHandle>) =
            if cfg.log.path.is_empty() { (LogSender::disabled(), None) } else { mcap_log::start(&cfg.log).map(|(s, h)| (s, Some(h)))? };
        let link = Arc::new(Link::open(&cfg.mavlink, Duration::from_millis(100))?);
        let session = zenoh_io::open(&cfg.zenoh)?;
        let planning = Planning::new(&cfg, setup.clone(), planner, predictor);
        let r = &setup.rollout;
        let trail_samples = planning.history_samples();
        let shared = Arc::new(Shared {
            clock: UnixClock::new(),
            frames: Frames::new(cfg.home_enu),
            vehicle: Mutex::new(Default::default()),
            inputs: Mutex::new(InputStore::new(cfg.inputs.clone(), trail_samples, r.dt).keep_points_s(cfg.collision_prevention.memory_s)),
            plan: Mutex::new(None),
            report: Mutex::new(Report { phase: "wait_autopilot", ..Default::default() }),
            stop: Arc::new(AtomicBool::new(false)),
            shutdown: AtomicBool::new(false),
            log,
        });
        let prefix = cfg.zenoh.prefix.clone();
        let subs = zenoh_io::subscribe_inputs(&session, &prefix, shared.clone())?;
        let mut others = vec![];

        let (sh, ln) = (shared.clone(), link.clone());
        others.push(spawn("mav-rx", move || rx_loop(sh, ln))?);

        let (sh, ses, plan_key) = (shared.clone(), session.clone(), zenoh_io::key(&prefix, "plan"));
        let sink: planning_loop::PlanSink = Box::new(move |b: &[u8]| zenoh_io::put(&ses, &plan_key, b.to_vec()));
        others.push(spawn("planning", move || planning_loop::run(sh, planning, sink))?);

        let (sh, ses, hz, hbt) = (shared.clone(), session.clone(), cfg.monitor.status_hz, cfg.mavlink.heartbeat_timeout_s);
        let (status_key, sp_key) = (zenoh_io::key(&prefix, "status"), zenoh_io::key(&prefix, "setpoint"));
        others.push(spawn("monitor", move || {
            while !sh.shutdown.load(Ordering::Relaxed) {
                let st = monitor::status(&sh, hbt);
                let now = sh.clock.now();
                sh.log.log_json(Topic::Status, now, &st);
                zenoh_io::put(&ses, &status_key, st.to_string().into_bytes());
                let (last, sent, cpr) = { let rep = lock(&sh.report); (rep.last_setpoint, rep.last_sent, rep.last_cp) };
                if let (Some(sp), Some(sent)) = (last, sent) {
                    zenoh_io::put(&ses, &sp_key, streamer::setpoint_json(&sp, &sent, &cpr, now, &sh).to_string().into_bytes());
                }
                sleep_unless(&sh, 1.0 / hz);
            }
        })?);

        let (sh, c2, m2) = (shared.clone(), cfg.clone(), setup);
        let streamer = Some(spawn("streamer", move || streamer::run(sh, link, c2, m2))?);
        Ok(Companion { shared, session, subs, streamer, others, log: log_handle, heartbeat_timeout: cfg.mavlink.heartbeat_timeout_s })
    }

    /// The flag a signal handler sets to request a graceful stop.
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.shared.stop.clone()
    }

    pub fn request_stop(&self) {
        self.shared.stop.store(true, Ordering::Relaxed);
    }

    /// True once the stop sequence has finished (or the streamer ended).
    pub fn finished(&self) -> bool {
        self.shared.shutdown.load(Ordering::Relaxed)
    }

    pub fn status(&self) -> serde_json::Value {
        monitor::status(&self.shared, self.heartbeat_timeout)
    }

    /// Wait for the stop sequence (request it first), then tear everything down and finalise the log.
    pub fn join(mut self) -> Result<RunSummary> {
        if let Some(s) = self.streamer.take() {
            let _ = s.join();
        }
        self.shared.shutdown.store(true, Ordering::Relaxed);
        for t in self.others.drain(..) {
            let _ = t.join();
        }
        let status = monitor::status(&self.shared, self.heartbeat_timeout);
        self.shared.log.log_json(Topic::Status, self.shared.clock.now(), &status);
        for s in self.subs.drain(..) {
            let _ = zenoh::Wait::wait(s.undeclare());
        }
        let _ = zenoh::Wait::wait(self.session.close());
        let log_counts = match self.log.take() {
            Some(h) => h.finish()?,
            None => LogCounts::new(),
        };
        Ok(RunSummary { log_counts, status })
    }
}

fn sleep_unless(sh: &Shared, secs: f64) {
    let end = std::time::Instant::now() + Duration::from_secs_f64(secs);
    while !sh.shutdown.load(Ordering::Relaxed) {
        let left = end.saturating_duration_since(std::time::Instant::now());
        if left.is_zero() {
            break;
        }
        std::thread::sleep(left.min(Duration::from_millis(50)));
    }
}

fn rx_loop(sh: Arc<Shared>, link: Arc<Link>) {
    let mut logged_error = false;
    while !sh.shutdown.load(Ordering::Relaxed) {
        match link.recv() {
            Ok(None) => {}
            Ok(Some((h, msg))) => {
                let now = sh.clock.now();
                let rec = mavlink_link::apply(&mut lock(&sh.vehicle), &h, &msg, now);
                lock(&sh.report).mavlink_rx += 1;
                if let Some((kind, json)) = rec {
                    if let Some(t) = Topic::from_vehicle_kind(kind) {
                        sh.log.log_json(t, now, &json);
                    }
                }
            }
            Err(RecvError::Transient) | Err(RecvError::Timeout) => {
                lock(&sh.report).mavlink_rx_errors += 1;
                if !logged_error {
                    eprintln!("companion: MAVLink receive error (counted; further ones silent)");
                    logged_error = true;
                }
            }
        }
    }
}
