//! The controller link: at the interface's rate, receive the controller's command frames and
//! send it the measurements; commands act through the bus's override mechanism.
//!
//! The link is the same over every transport: a [`Channel`] turns link values into frames and
//! back — [`crate::frame::Framed`] (the UDP frame, all values in one datagram) or
//! [`crate::can::CanChannel`] (CAN frames laid out by a DBC file, a command per signal).
//!
//! # Exchange (every `1/rate_hz` of simulation time)
//! 1. every frame waiting is decoded; a valid frame (where the transport numbers its frames:
//!    one answering a measurement frame drivelab sent, newer than the last one taken — so a
//!    frame with a made-up number cannot lock the link out, and a restarted controller is
//!    taken as soon as it answers) sets the override of each command it carries to
//!    `scale·value + offset`; a malformed frame is counted and dropped (never applied), an old
//!    one counted as stale, a CAN frame the DBC does not list for a command counted as ignored;
//! 2. the measurements are sent, `scale·bus value + offset`, with a new sequence number and
//!    the simulation time. A value the transport cannot carry (outside a CAN signal's raw
//!    range) is sent saturated and counted.
//!
//! # Late or missing frames
//! An exchange without a new valid frame keeps the last values (hold) and counts as missed.
//! When no valid frame has come for one period plus `timeout_ms` (the expected frame is that
//! late), every command goes to its failsafe (`release`: the vehicle's own controller takes
//! over again; `hold`; or a value), counted as a timeout; the next valid frame takes over
//! again. Before the controller's first frame the vehicle's own controllers drive.

use drivelab_core::signal::{Bus, Override};
use serde::Serialize;

use crate::interface::{Failsafe, Interface};

/// One frame taken from a channel.
#[derive(Debug, Clone, PartialEq)]
pub enum Incoming {
    /// A valid frame; the commands it carries are written and flagged `updated`. `seq` where
    /// the transport numbers its frames.
    Frame { seq: Option<u32> },
    /// Refused, with the reason; nothing was applied.
    Malformed(String),
    /// Well formed but carrying no command (another node's CAN frame).
    Ignored,
}

/// Link values to frames and back, over one transport.
pub trait Channel {
    /// Sends the measurements (link units) of simulation time `t`; returns how many values
    /// had to be saturated to fit their encoding.
    fn send(&mut self, seq: u32, t: f64, values: &[f64]) -> Result<u32, String>;
    /// Takes one waiting frame, if any, writing the commands it carries into `commands` and
    /// setting their `updated` flags.
    fn recv(
        &mut self,
        commands: &mut [f64],
        updated: &mut [bool],
    ) -> Result<Option<Incoming>, String>;
}

impl<C: Channel + ?Sized> Channel for Box<C> {
    fn send(&mut self, seq: u32, t: f64, values: &[f64]) -> Result<u32, String> {
        (**self).send(seq, t, values)
    }
    fn recv(
        &mut self,
        commands: &mut [f64],
        updated: &mut [bool],
    ) -> Result<Option<Incoming>, String> {
        (**self).recv(commands, updated)
    }
}

/// What the link counted.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LinkStats {
    /// Exchanges sent (one UDP frame, or one CAN frame per measurement message).
    pub frames_sent: u64,
    pub frames_received: u64,
    pub frames_malformed: u64,
    pub frames_stale: u64,
    /// Valid frames carrying no command (other traffic on a CAN bus).
    pub frames_ignored: u64,
    /// Measurement values sent saturated (outside what their CAN signal can carry).
    pub values_saturated: u64,
    /// Exchanges (after the controller's first frame) without a new frame.
    pub exchanges_missed: u64,
    /// Times the failsafe took over.
    pub timeouts: u64,
    /// Time spent in failsafe, s.
    pub failsafe_s: f64,
    /// Transport errors (send or receive).
    pub transport_errors: u64,
    /// The last malformed frame's or transport error's reason.
    pub last_problem: Option<String>,
}

/// The link between a running simulation and one external controller.
pub struct Link<C: Channel> {
    pub interface: Interface,
    pub channel: C,
    values: Vec<f64>,
    commands: Vec<f64>,
    updated: Vec<bool>,
    seq: u32,
    /// Measurement frames sent in all (the sequence numbers wrap; this does not).
    issued: u64,
    last_seq: Option<u32>,
    last_valid: Option<f64>,
    fresh: bool,
    period: f64,
    next: f64,
    failsafe: bool,
    pub stats: LinkStats,
}

impl<C: Channel> Link<C> {
    /// A link over `channel`; the first exchange is at `t0`.
    pub fn new(interface: Interface, channel: C, t0: f64) -> Self {
        let n_out = interface.measurements.len();
        let n_in = interface.commands.len();
        Self {
            period: 1.0 / interface.rate_hz,
            interface,
            channel,
            values: vec![0.0; n_out],
            commands: vec![0.0; n_in],
            updated: vec![false; n_in],
            seq: 0,
            issued: 0,
            last_seq: None,
            last_valid: None,
            fresh: false,
            next: t0,
            failsafe: false,
            stats: LinkStats::default(),
        }
    }

    /// Call once per model step at simulation time `t` (step `h`); exchanges when due.
    pub fn step(&mut self, t: f64, h: f64, bus: &mut Bus) {
        if self.failsafe {
            self.stats.failsafe_s += h;
        }
        if t + 1e-12 < self.next {
            return;
        }
        self.next += self.period;
        self.receive(t, bus);
        if let Some(last) = self.last_valid {
            if !self.fresh {
                self.stats.exchanges_missed += 1;
            }
            if !self.failsafe && t - last > self.period + self.interface.timeout_s + 1e-9 {
                self.failsafe = true;
                self.stats.timeouts += 1;
                for c in &self.interface.commands {
                    match c.failsafe {
                        Failsafe::Release => bus.clear_override(c.id),
                        Failsafe::Hold => {}
                        Failsafe::Value(v) => bus.set_override(c.id, Override::Constant(v)),
                    }
                }
            }
        }
        self.fresh = false;
        for (v, m) in self.values.iter_mut().zip(&self.interface.measurements) {
            *v = m.scale * bus.get(m.id) + m.offset;
        }
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        self.issued += 1;
        match self.channel.send(seq, t, &self.values) {
            Ok(saturated) => {
                self.stats.frames_sent += 1;
                self.stats.values_saturated += u64::from(saturated);
            }
            Err(e) => self.problem(e, true),
        }
    }

    /// How many frames ago drivelab sent sequence number `s` (0: the newest), if it did.
    fn age(&self, s: u32) -> Option<u64> {
        let age = u64::from(self.seq.wrapping_sub(1).wrapping_sub(s));
        (age < self.issued).then_some(age)
    }

    /// Whether a command frame numbered `s` answers a measurement frame drivelab sent, newer
    /// than the one the last frame taken answered.
    fn answers_a_newer_frame(&self, s: u32) -> bool {
        match (self.age(s), self.last_seq.and_then(|l| self.age(l))) {
            (None, _) => false,
            (Some(_), None) => true,
            (Some(a), Some(last)) => a < last,
        }
    }

    fn problem(&mut self, why: String, transport: bool) {
        if transport {
            self.stats.transport_errors += 1;
        } else {
            self.stats.frames_malformed += 1;
        }
        self.stats.last_problem = Some(why);
    }

    fn receive(&mut self, t: f64, bus: &mut Bus) {
        loop {
            self.updated.fill(false);
            let incoming = match self.channel.recv(&mut self.commands, &mut self.updated) {
                Ok(Some(i)) => i,
                Ok(None) => break,
                Err(e) => {
                    self.problem(e, true);
                    break;
                }
            };
            match incoming {
                Incoming::Malformed(why) => self.problem(format!("malformed frame: {why}"), false),
                Incoming::Ignored => self.stats.frames_ignored += 1,
                Incoming::Frame { seq: Some(s) } if !self.answers_a_newer_frame(s) => {
                    self.stats.frames_stale += 1;
                    self.stats.last_problem = Some(format!(
                        "frame {s} answers no measurement frame sent after the last one taken"
                    ));
                }
                Incoming::Frame { seq } => {
                    self.stats.frames_received += 1;
                    if seq.is_some() {
                        self.last_seq = seq;
                    }
                    self.last_valid = Some(t);
                    self.fresh = true;
                    self.failsafe = false;
                    for ((c, v), u) in self
                        .interface
                        .commands
                        .iter()
                        .zip(&self.commands)
                        .zip(&self.updated)
                    {
                        if *u {
                            bus.set_override(c.id, Override::Constant(c.scale * v + c.offset));
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{self, Framed, Transport};
    use crate::interface::Interface;
    use drivelab_core::signal::Registry;
    use std::collections::VecDeque;

    /// A loopback transport the test feeds by hand.
    #[derive(Default)]
    struct Loop {
        inbox: VecDeque<Vec<u8>>,
        sent: Vec<Vec<u8>>,
    }
    impl Transport for &mut Loop {
        fn send(&mut self, b: &[u8]) -> Result<(), String> {
            self.sent.push(b.to_vec());
            Ok(())
        }
        fn recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, String> {
            Ok(self.inbox.pop_front().map(|f| {
                buf[..f.len()].copy_from_slice(&f);
                f.len()
            }))
        }
    }

    fn setup(failsafe: &str) -> (Registry, Interface) {
        let mut r = Registry::new();
        r.register("Vehicle_Speed_kmh", "chassis", "").unwrap();
        r.register("GearboxCmd_Gear_1", "tcu", "").unwrap();
        let text = format!(
            "rate_hz = 100\ntimeout_ms = 10\n[udp]\nlisten = \"x\"\nsend_to = \"y\"\n[[measurement]]\nsignal = \"Vehicle_Speed_kmh\"\nscale = 2.0\n[[command]]\nsignal = \"GearboxCmd_Gear_1\"\noffset = 1.0\nfailsafe = {failsafe}\n"
        );
        let i = Interface::parse("if", &text, &r).unwrap();
        (r, i)
    }

    fn reply(seq: u32, v: f64) -> Vec<u8> {
        let mut b = Vec::new();
        frame::encode(&mut b, seq, 0.0, &[v]);
        b
    }

    #[test]
    fn commands_apply_hold_then_fail_safe_and_everything_is_counted() {
        let (r, i) = setup("7.0");
        let (vs, gear) = (
            r.lookup("Vehicle_Speed_kmh").unwrap(),
            r.lookup("GearboxCmd_Gear_1").unwrap(),
        );
        let mut bus = Bus::new(&r);
        let mut lp = Loop::default();
        {
            let mut link = Link::new(i, Framed::new(&mut lp), 0.0);
            bus.set(vs, 10.0);
            bus.set(gear, 2.0);
            let h = 0.001;
            let mut k = 0u64;
            let mut run = |link: &mut Link<Framed<&mut Loop>>, bus: &mut Bus, until: f64| {
                while (k as f64) * h < until - 1e-12 {
                    link.step(k as f64 * h, h, bus);
                    k += 1;
                }
            };
            run(&mut link, &mut bus, 0.005);
            assert_eq!(
                bus.get(gear),
                2.0,
                "the vehicle's own value before any frame"
            );
            link.channel.transport.inbox.push_back(reply(0, 3.0));
            link.channel.transport.inbox.push_back(b"garbage".to_vec());
            run(&mut link, &mut bus, 0.015);
            assert_eq!(bus.get(gear), 4.0, "scale·v + offset");
            // Stale frame ignored; then silence: held, then failsafe 7 after 10 + 10 ms.
            link.channel.transport.inbox.push_back(reply(0, 9.0));
            run(&mut link, &mut bus, 0.025);
            assert_eq!(bus.get(gear), 4.0, "held");
            run(&mut link, &mut bus, 0.045);
            assert_eq!(bus.get(gear), 7.0, "failsafe");
            // The answer to the measurement frame sent at 40 ms (sequence 4).
            link.channel.transport.inbox.push_back(reply(4, 1.0));
            run(&mut link, &mut bus, 0.055);
            assert_eq!(bus.get(gear), 2.0, "taken over again");
            let s = &link.stats;
            assert_eq!(
                (
                    s.frames_received,
                    s.frames_malformed,
                    s.frames_stale,
                    s.timeouts
                ),
                (2, 1, 1, 1)
            );
            assert!(s.exchanges_missed >= 2 && s.failsafe_s > 0.0, "{s:?}");
            // The stale frame came after the garbage: the last problem names it.
            assert!(s
                .last_problem
                .as_deref()
                .unwrap()
                .contains("frame 0 answers no"));
            assert_eq!(s.frames_sent, 6);
        }
        // Measurements went out scaled, with rising sequence numbers.
        let mut out = [0.0];
        let h0 = frame::decode(&lp.sent[0], 1, &mut out).unwrap();
        assert_eq!((h0.seq, out[0]), (0, 20.0));
        let h5 = frame::decode(&lp.sent[5], 1, &mut out).unwrap();
        assert_eq!(h5.seq, 5);
    }

    /// One frame with a made-up sequence number (0xFFFFFFFF) once made every later valid
    /// frame stale: only numbers drivelab sent count, so the next real answer is taken; an
    /// answer to an older frame than the last one taken is stale; a restarted controller,
    /// answering the newest frame it sees, is taken at once.
    #[test]
    fn only_answers_to_frames_sent_count_and_a_bogus_number_locks_nothing_out() {
        let (r, i) = setup("\"hold\"");
        let gear = r.lookup("GearboxCmd_Gear_1").unwrap();
        let mut bus = Bus::new(&r);
        let mut lp = Loop::default();
        let mut link = Link::new(i, Framed::new(&mut lp), 0.0);
        let mut k = 0u64;
        let mut exchange =
            |link: &mut Link<Framed<&mut Loop>>, bus: &mut Bus, reply_: Option<Vec<u8>>| {
                if let Some(f) = reply_ {
                    link.channel.transport.inbox.push_back(f);
                }
                for _ in 0..10 {
                    link.step(k as f64 * 0.001, 0.001, bus);
                    k += 1;
                }
            };
        exchange(&mut link, &mut bus, None); // frame 0 sent
        exchange(&mut link, &mut bus, Some(reply(u32::MAX, 6.0))); // frame 1 sent
        assert!(
            !bus.is_overridden(gear),
            "a frame never sent is not answered"
        );
        exchange(&mut link, &mut bus, Some(reply(1, 2.0))); // frame 2 sent
        assert_eq!(bus.get(gear), 3.0, "the real answer is taken");
        exchange(&mut link, &mut bus, Some(reply(0, 8.0))); // older than the last taken
        assert_eq!(bus.get(gear), 3.0);
        exchange(&mut link, &mut bus, Some(reply(3, 4.0)));
        assert_eq!(bus.get(gear), 5.0);
        // Many frames later a controller restarts and answers the newest frame it sees.
        for _ in 0..20 {
            exchange(&mut link, &mut bus, None);
        }
        exchange(&mut link, &mut bus, Some(reply(24, 1.0)));
        assert_eq!(bus.get(gear), 2.0, "the restarted controller is taken");
        let s = &link.stats;
        assert_eq!((s.frames_received, s.frames_stale), (3, 2), "{s:?}");
        assert!(s
            .last_problem
            .as_deref()
            .unwrap_or("")
            .contains("answers no"));
    }

    #[test]
    fn release_hands_the_signal_back_to_its_writer() {
        let (r, i) = setup("\"release\"");
        let gear = r.lookup("GearboxCmd_Gear_1").unwrap();
        let mut bus = Bus::new(&r);
        let mut lp = Loop::default();
        let mut link = Link::new(i, Framed::new(&mut lp), 0.0);
        link.step(0.0, 0.001, &mut bus);
        // The answer to frame 0, taken at the next exchange (10 ms).
        link.channel.transport.inbox.push_back(reply(0, 5.0));
        for k in 1..=10 {
            link.step(k as f64 * 0.001, 0.001, &mut bus);
        }
        assert!(bus.is_overridden(gear));
        for k in 11..50 {
            link.step(k as f64 * 0.001, 0.001, &mut bus);
        }
        assert!(!bus.is_overridden(gear));
        bus.set(gear, 3.0);
        assert_eq!(bus.get(gear), 3.0);
    }
}
