//! The PX4 offboard state machine as a pure transition function (time and vehicle state passed in,
//! commands returned). It never trusts a COMMAND_ACK for success — PX4 answers a mode request twice
//! (an immediate ACCEPTED, then the real result) — only the HEARTBEAT (`custom_mode` main mode 6,
//! `base_mode` armed flag). A rejection ACK only makes the retry come sooner.
//!
//! ```text
//! wait_autopilot ─hb+position─▶ prestream (hold ≥ prestream_s) ─▶ arming ─armed (hb)─▶ request_offboard
//!   ─OFFBOARD (hb)─▶ takeoff (climb over the hold point) ─altitude─▶ follow
//!   (`arm = false`, the default: prestream ─▶ wait_arm, streaming hold until the pilot arms ─armed─▶ request_offboard)
//! takeoff/follow ─mode left OFFBOARD or disarmed─▶ external (report, hold current position; re-request only if reclaim_offboard)
//! takeoff/follow ─nothing heard for link_loss_s─▶ link_lost (hold last position, keep state)
//!   ─heartbeat newer than the loss─▶ still OFFBOARD: takeoff/follow | armed, failsafe mode: request_offboard
//!   (after prestream_s of hold; never arm) ─OFFBOARD (hb)─▶ follow | disarmed or resume off: external
//! any ─stop─▶ stopping (hold stop_hold_s) ─▶ [landing (NAV_LAND until AUTO.LAND/disarmed)] ─▶ done
//! ```
use crate::config::OffboardCfg;
use crate::vehicle::{is_offboard, px4_main_mode, px4_sub_mode, VehicleState, PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND};
use fafp_types::Vec3;

/// MAV_CMD_DO_SET_MODE.
pub const CMD_DO_SET_MODE: u16 = 176;
/// After a rejection ACK of our mode request, retry this soon (s).
const REJECT_RETRY_S: f64 = 0.5;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    WaitAutopilot,
    PreStream { since: f64 },
    Arming { tries: u32, next_try: f64 },
    /// `arm = false`: streaming hold until the pilot arms the vehicle.
    WaitArm,
    RequestOffboard { tries: u32, next_try: f64, sent_at: f64 },
    /// `request_offboard = false`: streaming hold until the pilot selects OFFBOARD.
    WaitPilot,
    Takeoff,
    Follow,
    /// Pilot or failsafe took the vehicle out of OFFBOARD (or disarmed it).
    External,
    /// Nothing heard from the autopilot for `link_loss_s` while flying; `since` = when it was last heard.
    LinkLost { since: f64 },
    Failed { what: &'static str },
    Stopping { since: f64 },
    Landing { tries: u32, next_try: f64 },
    Done,
}

impl Phase {
    pub fn name(&self) -> &'static str {
        match self {
            Phase::WaitAutopilot => "wait_autopilot",
            Phase::PreStream { .. } => "prestream",
            Phase::Arming { .. } => "arming",
            Phase::WaitArm => "wait_arm",
            Phase::RequestOffboard { .. } => "request_offboard",
            Phase::WaitPilot => "wait_pilot",
            Phase::Takeoff => "takeoff",
            Phase::Follow => "follow",
            Phase::External => "external",
            Phase::LinkLost { .. } => "link_lost",
            Phase::Failed { .. } => "failed",
            Phase::Stopping { .. } => "stopping",
            Phase::Landing { .. } => "landing",
            Phase::Done => "done",
        }
    }
}

/// A command for the link to send (COMMAND_LONG to the autopilot).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// MAV_CMD_COMPONENT_ARM_DISARM (400), param1 = 1.
    Arm,
    /// MAV_CMD_DO_SET_MODE (176), param1 = 1 (custom mode), param2 = 6 (PX4 OFFBOARD).
    SetOffboard,
    /// MAV_CMD_NAV_LAND (21).
    Land,
}

/// What the streamer should send now (positions scene ENU).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Desired {
    /// No setpoints (no autopilot / position yet, or finished).
    Nothing,
    Hold(Vec3),
    Takeoff(Vec3),
    /// Sample the current plan (the streamer holds when inputs are stale or no plan is valid).
    Follow,
}

pub struct Offboard {
    cfg: OffboardCfg,
    heartbeat_timeout: f64,
    /// Flight altitude, scene z.
    altitude: f32,
    phase: Phase,
    hold: Vec3,
    /// Phase changes since the last [`Offboard::take_transitions`]: (time, from, to).
    transitions: Vec<(f64, &'static str, &'static str)>,
    /// In the re-handshake after a link loss (never arm; a new loss is a loss again).
    resuming: bool,
    /// Link losses seen while flying, and how many ended back in OFFBOARD under our control.
    pub link_losses: u64,
    pub link_resumes: u64,
}

impl Offboard {
    pub fn new(cfg: OffboardCfg, heartbeat_timeout: f64, altitude: f32) -> Self {
        Offboard {
            cfg,
            heartbeat_timeout,
            altitude,
            phase: Phase::WaitAutopilot,
            hold: Vec3::zeros(),
            transitions: vec![],
            resuming: false,
            link_losses: 0,
            link_resumes: 0,
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn take_transitions(&mut self) -> Vec<(f64, &'static str, &'static str)> {
        std::mem::take(&mut self.transitions)
    }

    fn go(&mut self, now: f64, to: Phase) {
        if self.phase.name() != to.name() {
            self.transitions.push((now, self.phase.name(), to.name()));
        }
        self.phase = to;
    }

    fn flying(v: &VehicleState) -> bool {
        v.offboard() && v.armed()
    }

    /// Enter the flight phases once OFFBOARD and armed are confirmed.
    fn enter_flight(&mut self, now: f64, pos: Vec3) {
        self.hold = pos;
        if std::mem::take(&mut self.resuming) {
            self.link_resumes += 1;
        }
        if self.cfg.takeoff && pos.z < self.altitude - self.cfg.altitude_tolerance {
            self.go(now, Phase::Takeoff);
        } else {
            self.go(now, Phase::Follow);
        }
    }

    fn after_arm(&mut self, now: f64, v: &VehicleState, pos: Vec3) {
        if Self::flying(v) {
            self.enter_flight(now, pos);
        } else if self.cfg.request_offboard {
            self.go(now, Phase::RequestOffboard { tries: 0, next_try: now, sent_at: now });
        } else {
            self.go(now, Phase::WaitPilot);
        }
    }

    /// One tick. `position` is the vehicle position in the scene frame (None until known).
    pub fn step(&mut self, now: f64, v: &VehicleState, position: Option<Vec3>, stop: bool) -> Vec<Command> {
        let mut cmds = vec![];
        let hb = v.heartbeat_fresh(now, self.heartbeat_timeout);
        if stop && !matches!(self.phase, Phase::Stopping { .. } | Phase::Landing { .. } | Phase::Done) {
            match (self.phase, position) {
                (Phase::WaitAutopilot, _) | (_, None) => self.go(now, Phase::Done),
                (_, Some(p)) => {
                    self.hold = p;
                    self.go(now, Phase::Stopping { since: now });
                }
            }
            return cmds;
        }
        let Some(pos) = position else {
            return cmds;
        };
        let flying_phase = matches!(self.phase, Phase::Takeoff | Phase::Follow) || (self.resuming && matches!(self.phase, Phase::RequestOffboard { .. }));
        if flying_phase && !v.link_fresh(now, self.cfg.link_loss_s) {
            // `pos` is the last position heard: hold it (setpoints keep flowing in case only the downlink is gone).
            self.hold = pos;
            self.link_losses += 1;
            self.resuming = false;
            self.go(now, Phase::LinkLost { since: v.last_rx_at.unwrap_or(now) });
            return cmds;
        }
        let retry = self.cfg.retry_s;
        match self.phase {
            Phase::WaitAutopilot => {
                if hb {
                    self.hold = pos;
                    self.go(now, Phase::PreStream { since: now });
                }
            }
            Phase::PreStream { since } => {
                if now - since >= self.cfg.prestream_s {
                    if v.armed() {
                        self.after_arm(now, v, pos);
                    } else if self.cfg.arm {
                        self.go(now, Phase::Arming { tries: 0, next_try: now });
                    } else {
                        self.go(now, Phase::WaitArm);
                    }
                }
            }
            Phase::WaitArm => {
                if v.armed() {
                    self.after_arm(now, v, pos);
                }
            }
            Phase::Arming { tries, next_try } => {
                if v.armed() {
                    self.after_arm(now, v, pos);
                } else if now >= next_try {
                    if tries >= self.cfg.max_tries {
                        self.go(now, Phase::Failed { what: "arm" });
                    } else {
                        cmds.push(Command::Arm);
                        self.phase = Phase::Arming { tries: tries + 1, next_try: now + retry };
                    }
                }
            }
            Phase::RequestOffboard { tries, mut next_try, sent_at } => {
                if Self::flying(v) {
                    self.enter_flight(now, pos);
                } else if self.resuming && !v.armed() {
                    // Disarmed while we could not hear it (landed by the failsafe): never re-arm on our own.
                    self.resuming = false;
                    self.hold = pos;
                    self.go(now, Phase::External);
                } else if self.cfg.arm && !v.armed() && tries > 0 {
                    // PX4 disarms a vehicle that does not take off: arm again first.
                    self.go(now, Phase::Arming { tries: 0, next_try: now });
                } else if !self.cfg.arm && !v.armed() {
                    // Disarmed before OFFBOARD (the pilot, or PX4's auto-disarm): wait for the pilot again.
                    self.go(now, Phase::WaitArm);
                } else {
                    if let Some(a) = v.last_ack {
                        if tries > 0 && a.command == CMD_DO_SET_MODE && a.at >= sent_at && a.result != 0 && a.result != 5 {
                            next_try = next_try.min(a.at + REJECT_RETRY_S);
                        }
                    }
                    if now >= next_try {
                        if tries >= self.cfg.max_tries {
                            self.go(now, Phase::Failed { what: "offboard" });
                        } else {
                            cmds.push(Command::SetOffboard);
                            self.phase = Phase::RequestOffboard { tries: tries + 1, next_try: now + retry, sent_at: now };
                        }
                    } else {
                        self.phase = Phase::RequestOffboard { tries, next_try, sent_at };
                    }
                }
            }
            Phase::WaitPilot | Phase::Failed { .. } => {
                if Self::flying(v) {
                    self.enter_flight(now, pos);
                }
            }
            Phase::Takeoff => {
                if !Self::flying(v) {
                    self.hold = pos;
                    self.go(now, Phase::External);
                } else if (pos.z - self.altitude).abs() < self.cfg.altitude_tolerance {
                    self.go(now, Phase::Follow);
                }
            }
            Phase::Follow => {
                if !Self::flying(v) {
                    self.hold = pos;
                    self.go(now, Phase::External);
                }
            }
            Phase::External => {
                // Do not fight the pilot: hold wherever the vehicle is, so a switch back is smooth.
                self.hold = pos;
                if Self::flying(v) {
                    self.enter_flight(now, pos);
                } else if self.cfg.reclaim_offboard && hb && v.armed() {
                    self.go(now, Phase::RequestOffboard { tries: 0, next_try: now, sent_at: now });
                }
            }
            Phase::LinkLost { since } => {
                // Back once a heartbeat newer than the loss says which mode the vehicle is in now.
                if v.heartbeat_at.is_some_and(|t| t > since) {
                    self.hold = pos;
                    if Self::flying(v) {
                        self.link_resumes += 1;
                        self.enter_flight(now, pos);
                    } else if v.armed() && self.cfg.resume_after_link_loss && self.cfg.request_offboard {
                        // PX4's offboard-loss failsafe took it: stream hold here first, then ask again.
                        self.resuming = true;
                        self.go(now, Phase::RequestOffboard { tries: 0, next_try: now + self.cfg.prestream_s, sent_at: now });
                    } else {
                        self.go(now, Phase::External);
                    }
                }
            }
            Phase::Stopping { since } => {
                if now - since >= self.cfg.stop_hold_s {
                    if self.cfg.land_on_stop && v.armed() && hb {
                        self.go(now, Phase::Landing { tries: 0, next_try: now });
                    } else {
                        self.go(now, Phase::Done);
                    }
                }
            }
            Phase::Landing { tries, next_try } => {
                let landing = px4_main_mode(v.custom_mode) == PX4_MAIN_AUTO && px4_sub_mode(v.custom_mode) == PX4_SUB_AUTO_LAND;
                if landing || !v.armed() || !hb || tries >= self.cfg.max_tries && now >= next_try {
                    self.go(now, Phase::Done);
                } else if now >= next_try {
                    cmds.push(Command::Land);
                    self.phase = Phase::Landing { tries: tries + 1, next_try: now + retry };
                }
            }
            Phase::Done => {}
        }
        cmds
    }

    pub fn desired(&self) -> Desired {
        match self.phase {
            Phase::WaitAutopilot | Phase::Done => Desired::Nothing,
            Phase::Takeoff => Desired::Takeoff(Vec3::new(self.hold.x, self.hold.y, self.altitude)),
            Phase::Follow => Desired::Follow,
            _ => Desired::Hold(self.hold),
        }
    }

    /// True while OFFBOARD is ours (takeoff or follow).
    pub fn in_control(&self, v: &VehicleState) -> bool {
        matches!(self.phase, Phase::Takeoff | Phase::Follow) && is_offboard(v.custom_mode)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOITER: u32 = 0x0304_0000;
    const OFFB: u32 = 0x0006_0000;
    const POSCTL: u32 = 0x0003_0000;

    /// The harness's and the demo's setting: the companion arms the vehicle itself.
    fn cfg() -> OffboardCfg {
        OffboardCfg { arm: true, ..OffboardCfg::default() }
    }

    #[test]
    fn by_default_streams_and_waits_for_the_pilot_to_arm() {
        assert!(!OffboardCfg::default().arm, "arming must be opt-in");
        let mut m = Offboard::new(OffboardCfg::default(), 3.0, 2.5);
        let mut cmds = run(&mut m, 0.0, 10.0, GROUND, |t| heard(POSCTL, false, t));
        assert!(cmds.is_empty(), "sent {cmds:?} to a disarmed vehicle");
        assert_eq!(m.phase().name(), "wait_arm");
        assert_eq!(m.desired(), Desired::Hold(GROUND));
        // The pilot arms: now OFFBOARD is requested (never an arm command).
        cmds = run(&mut m, 10.0, 10.5, GROUND, |t| heard(POSCTL, true, t));
        assert!(!cmds.is_empty() && cmds.iter().all(|c| c.1 == Command::SetOffboard), "{cmds:?}");
        // Disarmed again before OFFBOARD: back to waiting.
        run(&mut m, 10.5, 11.0, GROUND, |t| heard(POSCTL, false, t));
        assert_eq!(m.phase().name(), "wait_arm");
    }

    fn veh(mode: u32, armed: bool, t: f64) -> VehicleState {
        let mut v = VehicleState::default();
        v.on_heartbeat(1, 1, mode, if armed { 0x80 } else { 0 }, t);
        v
    }

    const GROUND: Vec3 = Vec3::new(0.0, 0.0, 0.0);

    #[test]
    fn handshake_order_and_ack_not_trusted() {
        let mut m = Offboard::new(cfg(), 3.0, 2.5);
        assert_eq!(m.desired(), Desired::Nothing);
        let mut v = veh(LOITER, false, 0.0);
        assert!(m.step(0.0, &v, Some(GROUND), false).is_empty());
        assert_eq!(m.phase().name(), "prestream");
        assert_eq!(m.desired(), Desired::Hold(GROUND));
        // no command before the prestream second is over
        assert!(m.step(0.95, &v, Some(GROUND), false).is_empty());
        m.step(1.0, &v, Some(GROUND), false);
        assert_eq!(m.phase().name(), "arming");
        assert_eq!(m.step(1.05, &v, Some(GROUND), false), vec![Command::Arm]);
        // ACK alone does not count: still arming, resent after retry_s
        v.on_ack(400, 0, 1.1);
        assert!(m.step(1.2, &v, Some(GROUND), false).is_empty());
        assert_eq!(m.step(1.05 + 1.5, &v, Some(GROUND), false), vec![Command::Arm]);
        v.on_heartbeat(1, 1, LOITER, 0x80, 2.6);
        m.step(2.6, &v, Some(GROUND), false);
        assert_eq!(m.phase().name(), "request_offboard");
        assert_eq!(m.step(2.65, &v, Some(GROUND), false), vec![Command::SetOffboard]);
        // PX4: ACCEPTED first (ignored), then TEMPORARILY_REJECTED → retry after 0.5 s, not 1.5 s
        v.on_ack(CMD_DO_SET_MODE, 0, 2.66);
        assert!(m.step(2.7, &v, Some(GROUND), false).is_empty());
        v.on_ack(CMD_DO_SET_MODE, 1, 2.7);
        assert!(m.step(3.1, &v, Some(GROUND), false).is_empty());
        assert_eq!(m.step(3.25, &v, Some(GROUND), false), vec![Command::SetOffboard]);
        // the heartbeat confirms → takeoff over the hold point
        v.on_heartbeat(1, 1, OFFB, 0x80, 3.5);
        m.step(3.5, &v, Some(GROUND), false);
        assert_eq!(m.desired(), Desired::Takeoff(Vec3::new(0.0, 0.0, 2.5)));
        v.on_local_position(Vec3::zeros(), Vec3::zeros(), 4.95);
        m.step(5.0, &v, Some(Vec3::new(0.0, 0.0, 2.4)), false);
        assert_eq!(m.desired(), Desired::Follow);
        let names: Vec<_> = m.take_transitions().iter().map(|t| t.2).collect();
        assert_eq!(names, ["prestream", "arming", "request_offboard", "takeoff", "follow"]);
    }

    #[test]
    fn mode_loss_not_fought_unless_configured() {
        let mut m = Offboard::new(cfg(), 3.0, 2.5);
        let v = veh(OFFB, true, 0.0);
        let p = Vec3::new(1.0, 1.0, 2.5);
        m.step(0.0, &v, Some(p), false);
        m.step(1.0, &v, Some(p), false);
        assert_eq!(m.phase(), Phase::Follow);
        let v2 = veh(POSCTL, true, 2.0);
        m.step(2.0, &v2, Some(p), false);
        assert_eq!(m.phase(), Phase::External);
        for t in [3.0, 10.0, 30.0] {
            assert!(m.step(t, &veh(POSCTL, true, t), Some(p + Vec3::new(t as f32, 0.0, 0.0)), false).is_empty());
        }
        assert_eq!(m.desired(), Desired::Hold(p + Vec3::new(30.0, 0.0, 0.0)), "holds where the pilot left it");
        // pilot switches back → follow again
        m.step(31.0, &veh(OFFB, true, 31.0), Some(p), false);
        assert_eq!(m.phase(), Phase::Follow);
        // reclaim
        let mut m = Offboard::new(OffboardCfg { reclaim_offboard: true, ..cfg() }, 3.0, 2.5);
        m.step(0.0, &v, Some(p), false);
        m.step(1.0, &v, Some(p), false);
        m.step(2.0, &v2, Some(p), false);
        m.step(2.05, &v2, Some(p), false);
        assert_eq!(m.step(2.1, &v2, Some(p), false), vec![Command::SetOffboard]);
    }

    #[test]
    fn stop_holds_then_lands() {
        let mut m = Offboard::new(OffboardCfg { land_on_stop: true, ..cfg() }, 3.0, 2.5);
        let v = veh(OFFB, true, 0.0);
        let p = Vec3::new(1.0, 1.0, 2.5);
        m.step(0.0, &v, Some(p), false);
        m.step(1.0, &v, Some(p), false);
        m.step(2.0, &v, Some(p + Vec3::new(0.5, 0.0, 0.0)), true);
        assert_eq!(m.desired(), Desired::Hold(p + Vec3::new(0.5, 0.0, 0.0)));
        m.step(2.5, &v, Some(p), true);
        assert_eq!(m.phase().name(), "stopping");
        m.step(3.0, &veh(OFFB, true, 3.0), Some(p), true);
        assert_eq!(m.step(3.05, &veh(OFFB, true, 3.0), Some(p), true), vec![Command::Land]);
        m.step(3.5, &veh(0x0604_0000, true, 3.5), Some(p), true);
        assert_eq!(m.phase(), Phase::Done);
        // stop before any autopilot: done at once
        let mut m = Offboard::new(cfg(), 3.0, 2.5);
        m.step(0.0, &VehicleState::default(), None, true);
        assert_eq!(m.phase(), Phase::Done);
    }

    /// A vehicle state that has heard heartbeat + position at `t`.
    fn heard(mode: u32, armed: bool, t: f64) -> VehicleState {
        let mut v = veh(mode, armed, t);
        v.on_local_position(Vec3::zeros(), Vec3::zeros(), t);
        v
    }

    /// Run the machine at 20 Hz over [t0, t1) with `f(t)` giving the vehicle; returns the commands.
    fn run(m: &mut Offboard, t0: f64, t1: f64, p: Vec3, f: impl Fn(f64) -> VehicleState) -> Vec<(f64, Command)> {
        let mut out = vec![];
        let mut t = t0;
        while t < t1 {
            out.extend(m.step(t, &f(t), Some(p), false).into_iter().map(|c| (t, c)));
            t += 0.05;
        }
        out
    }

    #[test]
    fn started_on_an_airborne_vehicle_takes_it_over_without_arming_or_climbing() {
        // The companion restarted while PX4's offboard-loss failsafe holds the vehicle in POSCTL at altitude.
        let mut m = Offboard::new(cfg(), 3.0, 2.5);
        let air = Vec3::new(3.0, -1.0, 2.45);
        let cmds = run(&mut m, 0.0, 1.5, air, |t| heard(POSCTL, true, t));
        assert_eq!(cmds.iter().map(|c| c.1).collect::<Vec<_>>(), vec![Command::SetOffboard], "no Arm, one mode request");
        assert!(cmds[0].0 >= 1.0, "hold streamed prestream_s first: {cmds:?}");
        assert_eq!(m.desired(), Desired::Hold(air), "holds where it is, not on the ground");
        run(&mut m, 1.5, 2.0, air, |t| heard(OFFB, true, t));
        assert_eq!(m.phase(), Phase::Follow, "at altitude: straight to follow, no takeoff");
        let names: Vec<_> = m.take_transitions().iter().map(|t| t.2).collect();
        assert_eq!(names, ["prestream", "request_offboard", "follow"]);
    }

    #[test]
    fn link_loss_holds_then_rehandshakes_after_the_failsafe() {
        let mut m = Offboard::new(cfg(), 3.0, 2.5);
        let p = Vec3::new(5.0, 5.0, 2.5);
        run(&mut m, 0.0, 1.2, p, |t| heard(OFFB, true, t));
        assert_eq!(m.phase(), Phase::Follow);
        // Link gone at 2.0 (nothing heard); PX4 enters its failsafe (POSCTL) meanwhile.
        run(&mut m, 1.2, 2.0, p, |t| heard(OFFB, true, t));
        let silent = heard(OFFB, true, 1.95);
        assert!(run(&mut m, 2.0, 2.9, p, |_| silent).is_empty());
        assert_eq!(m.phase(), Phase::Follow, "not lost before link_loss_s");
        run(&mut m, 2.9, 5.0, p, |_| silent);
        assert_eq!(m.phase(), Phase::LinkLost { since: 1.95 });
        assert_eq!(m.desired(), Desired::Hold(p));
        assert_eq!(m.link_losses, 1);
        // Link back at 5.0: positions first (the old heartbeat still says OFFBOARD: not trusted) …
        let mut v = silent;
        v.on_local_position(Vec3::zeros(), Vec3::zeros(), 5.0);
        m.step(5.0, &v, Some(p), false);
        assert_eq!(m.phase(), Phase::LinkLost { since: 1.95 }, "waits for a heartbeat newer than the loss");
        // … then the heartbeat: POSCTL, armed → hold for prestream_s, then DO_SET_MODE, never Arm.
        let cmds = run(&mut m, 5.3, 7.0, p, |t| heard(POSCTL, true, t));
        assert_eq!(cmds.iter().map(|c| c.1).collect::<Vec<_>>(), vec![Command::SetOffboard]);
        assert!(cmds[0].0 >= 6.3 - 1e-9, "{cmds:?}");
        run(&mut m, 7.0, 7.2, p, |t| heard(OFFB, true, t));
        assert_eq!(m.phase(), Phase::Follow);
        assert_eq!((m.link_losses, m.link_resumes), (1, 1));
        let names: Vec<_> = m.take_transitions().iter().map(|t| t.2).collect();
        assert_eq!(names, ["prestream", "follow", "link_lost", "request_offboard", "follow"]);
    }

    #[test]
    fn link_loss_outcomes_without_the_failsafe_or_when_disarmed() {
        let p = Vec3::new(5.0, 5.0, 2.5);
        let silent = heard(OFFB, true, 1.95);
        let lose = |m: &mut Offboard| {
            run(m, 0.0, 2.0, p, |t| heard(OFFB, true, t));
            run(m, 2.0, 3.5, p, |_| silent);
            assert_eq!(m.phase().name(), "link_lost");
        };
        // Still OFFBOARD when it comes back (PX4 kept our stream): follow at once.
        let mut m = Offboard::new(cfg(), 3.0, 2.5);
        lose(&mut m);
        assert!(run(&mut m, 3.5, 3.6, p, |t| heard(OFFB, true, t)).is_empty());
        assert_eq!((m.phase(), m.link_resumes), (Phase::Follow, 1));
        // Landed and disarmed meanwhile: never re-arm.
        let mut m = Offboard::new(cfg(), 3.0, 2.5);
        lose(&mut m);
        assert!(run(&mut m, 3.5, 8.0, p, |t| heard(LOITER, false, t)).is_empty());
        assert_eq!(m.phase(), Phase::External);
        // Resume switched off: a failsafe mode found on return is treated like a pilot switch.
        let mut m = Offboard::new(OffboardCfg { resume_after_link_loss: false, ..cfg() }, 3.0, 2.5);
        lose(&mut m);
        assert!(run(&mut m, 3.5, 8.0, p, |t| heard(POSCTL, true, t)).is_empty());
        assert_eq!(m.phase(), Phase::External);
        // Lost again during the re-handshake: back to link_lost, still no Arm.
        let mut m = Offboard::new(cfg(), 3.0, 2.5);
        lose(&mut m);
        run(&mut m, 3.5, 4.0, p, |t| heard(POSCTL, true, t));
        assert_eq!(m.phase().name(), "request_offboard");
        let again = heard(POSCTL, true, 3.95);
        let cmds = run(&mut m, 4.0, 9.0, p, |_| again);
        assert!(cmds.iter().all(|c| c.1 == Command::SetOffboard), "{cmds:?}");
        assert_eq!((m.phase().name(), m.link_losses), ("link_lost", 2));
    }

    #[test]
    fn gives_up_after_max_tries_but_keeps_holding() {
        let mut m = Offboard::new(OffboardCfg { arm: false, max_tries: 2, ..cfg() }, 3.0, 2.5);
        let v = veh(LOITER, true, 0.0);
        let mut sent = 0;
        let mut t = 0.0;
        while t < 20.0 {
            let mut vv = v;
            vv.heartbeat_at = Some(t);
            sent += m.step(t, &vv, Some(GROUND), false).len();
            t += 0.05;
        }
        assert_eq!(sent, 2);
        assert_eq!(m.phase(), Phase::Failed { what: "offboard" });
        assert_eq!(m.desired(), Desired::Hold(GROUND));
    }
}
