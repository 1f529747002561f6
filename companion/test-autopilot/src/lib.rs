//! # fafp-test-autopilot — a minimal PX4-like MAVLink peer for the Rust tests (not a simulator, not
//! part of any library's API; the PX4 emulator users fly against is `sitl_harness`'s): it sends to the
//! companion's `udpin` port like PX4 does, heartbeats with PX4 custom modes, streams
//! LOCAL_POSITION_NED of a point-mass that moves toward the setpoint while armed in OFFBOARD, and
//! answers ARM and DO_SET_MODE. Like PX4 it answers a mode request twice (ACCEPTED, then the real
//! result) and can reject the first request (`reject_first_mode`). It records what it received.
use mavlink::dialects::common::{self as c, MavMessage};
use mavlink::{Connectable, MavConnection, MavHeader, MavlinkVersion, UdpConfig, UdpMode};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub const LOITER: u32 = 0x0304_0000;
pub const OFFBOARD: u32 = 0x0006_0000;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetpointRx {
    /// Seconds since the peer started.
    pub t: f64,
    pub pos: [f32; 3],
    pub vel: [f32; 3],
    pub yaw: f32,
    pub type_mask: u16,
    pub frame_local_ned: bool,
}

#[derive(Clone, Debug, Default)]
pub struct Record {
    pub setpoints: Vec<SetpointRx>,
    /// (t, command id) of every COMMAND_LONG.
    pub commands: Vec<(f64, u16)>,
    pub companion_heartbeats: Vec<(f64, u8, u8)>,
    pub offboard_since: Option<f64>,
    pub armed_at: Option<f64>,
}

#[derive(Clone, Debug)]
pub struct FakeOptions {
    /// `udpout:` target: the companion's port.
    pub companion: String,
    pub heartbeat_hz: f64,
    pub reject_first_mode: bool,
    /// OFFBOARD shows in the heartbeat this long after an accepted request (PX4: ~1 s).
    pub mode_delay_s: f64,
    pub max_speed: f32,
}

impl FakeOptions {
    pub fn new(companion_port: u16) -> Self {
        FakeOptions { companion: format!("127.0.0.1:{companion_port}"), heartbeat_hz: 5.0, reject_first_mode: true, mode_delay_s: 0.3, max_speed: 4.0 }
    }
}

pub struct FakeAutopilot {
    pub record: Arc<Mutex<Record>>,
    /// Force a mode (e.g. POSCTL) as if the pilot switched.
    pub force_mode: Arc<Mutex<Option<u32>>>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

struct Sim {
    mode: u32,
    armed: bool,
    pos: [f32; 3],
    vel: [f32; 3],
    target: Option<[f32; 3]>,
    mode_at: Option<f64>,
    mode_requests: u32,
}

impl FakeAutopilot {
    pub fn start(o: FakeOptions) -> std::io::Result<Self> {
        let mut conn = UdpConfig::new(o.companion.clone(), UdpMode::Udpout).read_timeout(Duration::from_millis(20)).connect::<MavMessage>()?;
        conn.set_protocol_version(MavlinkVersion::V2);
        conn.set_allow_recv_any_version(true);
        let conn = Arc::new(conn);
        let record = Arc::new(Mutex::new(Record::default()));
        let force_mode = Arc::new(Mutex::new(None));
        let stop = Arc::new(AtomicBool::new(false));
        let sim = Arc::new(Mutex::new(Sim { mode: LOITER, armed: false, pos: [0.0; 3], vel: [0.0; 3], target: None, mode_at: None, mode_requests: 0 }));
        let start = Instant::now();
        let hdr = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        // sender: heartbeat + position + physics at 50 Hz
        let (cn, sm, st, fm, rec) = (conn.clone(), sim.clone(), stop.clone(), force_mode.clone(), record.clone());
        let opts = o.clone();
        let tx = std::thread::spawn(move || {
            let dt = 0.02f32;
            let mut k = 0u64;
            let hb_every = ((50.0 / opts.heartbeat_hz).round() as u64).max(1);
            while !st.load(Ordering::Relaxed) {
                let t = start.elapsed().as_secs_f64();
                let (hb, lp) = {
                    let mut s = sm.lock().unwrap_or_else(|p| p.into_inner());
                    if let Some(m) = *fm.lock().unwrap_or_else(|p| p.into_inner()) {
                        s.mode = m;
                    }
                    if s.mode_at.is_some_and(|at| t >= at) {
                        s.mode = OFFBOARD;
                        s.mode_at = None;
                        rec.lock().unwrap_or_else(|p| p.into_inner()).offboard_since.get_or_insert(t);
                    }
                    // point mass: velocity toward the position setpoint, limited
                    let go = s.armed && s.mode == OFFBOARD;
                    let tgt = if go { s.target.unwrap_or(s.pos) } else { s.pos };
                    for i in 0..3 {
                        let v = ((tgt[i] - s.pos[i]) * 2.0).clamp(-opts.max_speed, opts.max_speed);
                        s.vel[i] = if go { v } else { 0.0 };
                        s.pos[i] += s.vel[i] * dt;
                    }
                    let hb = MavMessage::HEARTBEAT(c::HEARTBEAT_DATA {
                        custom_mode: s.mode,
                        mavtype: c::MavType::MAV_TYPE_QUADROTOR,
                        autopilot: c::MavAutopilot::MAV_AUTOPILOT_PX4,
                        base_mode: c::MavModeFlag::from_bits_truncate(if s.armed { 0x80 | 0x1d } else { 0x1d }),
                        system_status: c::MavState::MAV_STATE_STANDBY,
                        mavlink_version: 3,
                    });
                    let lp = MavMessage::LOCAL_POSITION_NED(c::LOCAL_POSITION_NED_DATA {
                        time_boot_ms: (t * 1000.0) as u32,
                        x: s.pos[0],
                        y: s.pos[1],
                        z: s.pos[2],
                        vx: s.vel[0],
                        vy: s.vel[1],
                        vz: s.vel[2],
                    });
                    (hb, lp)
                };
                if k % hb_every == 0 {
                    let _ = cn.send(&hdr, &hb);
                }
                let _ = cn.send(&hdr, &lp);
                k += 1;
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        // receiver
        let (cn, sm, st, rec) = (conn.clone(), sim.clone(), stop.clone(), record.clone());
        let rx = std::thread::spawn(move || {
            // Stands in for PX4's own real-time scheduling; best effort.
            let _ = fafp_runtime::rt::set_realtime(30);
            while !st.load(Ordering::Relaxed) {
                let Ok((h, msg)) = cn.recv() else { continue };
                let t = start.elapsed().as_secs_f64();
                let mut r = rec.lock().unwrap_or_else(|p| p.into_inner());
                match msg {
                    MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => {
                        r.setpoints.push(SetpointRx {
                            t,
                            pos: [m.x, m.y, m.z],
                            vel: [m.vx, m.vy, m.vz],
                            yaw: m.yaw,
                            type_mask: m.type_mask.bits(),
                            frame_local_ned: m.coordinate_frame == c::MavFrame::MAV_FRAME_LOCAL_NED,
                        });
                        sm.lock().unwrap_or_else(|p| p.into_inner()).target = Some([m.x, m.y, m.z]);
                    }
                    MavMessage::HEARTBEAT(hb) => r.companion_heartbeats.push((t, hb.mavtype as u8, h.component_id)),
                    MavMessage::COMMAND_LONG(cmd) => {
                        let id = cmd.command as u16;
                        r.commands.push((t, id));
                        let mut s = sm.lock().unwrap_or_else(|p| p.into_inner());
                        let ack = |res: c::MavResult| {
                            MavMessage::COMMAND_ACK(c::COMMAND_ACK_DATA { command: cmd.command, result: res, ..Default::default() })
                        };
                        match cmd.command {
                            c::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                                s.armed = cmd.param1 == 1.0;
                                r.armed_at.get_or_insert(t);
                                let _ = cn.send(&hdr, &ack(c::MavResult::MAV_RESULT_ACCEPTED));
                            }
                            c::MavCmd::MAV_CMD_DO_SET_MODE => {
                                s.mode_requests += 1;
                                let _ = cn.send(&hdr, &ack(c::MavResult::MAV_RESULT_ACCEPTED));
                                let ok = cmd.param1 == 1.0 && cmd.param2 == 6.0 && !(o.reject_first_mode && s.mode_requests == 1);
                                let real = if ok { c::MavResult::MAV_RESULT_ACCEPTED } else { c::MavResult::MAV_RESULT_TEMPORARILY_REJECTED };
                                let _ = cn.send(&hdr, &ack(real));
                                if ok && s.mode != OFFBOARD {
                                    s.mode_at = Some(t + o.mode_delay_s);
                                }
                            }
                            c::MavCmd::MAV_CMD_NAV_LAND => {
                                s.mode = 0x0604_0000;
                                let _ = cn.send(&hdr, &ack(c::MavResult::MAV_RESULT_ACCEPTED));
                            }
                            _ => {
                                let _ = cn.send(&hdr, &ack(c::MavResult::MAV_RESULT_UNSUPPORTED));
                            }
                        }
                    }
                    _ => {}
                }
            }
        });
        Ok(FakeAutopilot { record, force_mode, stop, threads: vec![tx, rx] })
    }

    pub fn snapshot(&self) -> Record {
        self.record.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    pub fn stop(mut self) -> Record {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        self.snapshot()
    }
}

/// Intervals between consecutive received setpoints (s).
pub fn intervals(sp: &[SetpointRx]) -> Vec<f64> {
    sp.windows(2).map(|w| w[1].t - w[0].t).collect()
}

/// p50, p99 and max of |interval − nominal| in milliseconds.
pub fn jitter_ms(intervals: &[f64], nominal: f64) -> (f64, f64, f64) {
    let mut d: Vec<f64> = intervals.iter().map(|i| (i - nominal).abs() * 1e3).collect();
    if d.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    d.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| d[((d.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99), d[d.len() - 1])
}
