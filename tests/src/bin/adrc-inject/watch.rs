//! What the injector sees of the loop: the newest real sample of every stream, the monitor's
//! progress and the rejections each reader reported. Both the lockstep hold and the publishing
//! judge the loop by it.

use std::time::Duration;

use adrc_common::gate::{TickGate, Verdict};
use adrc_common::sample::{Estimate, Header, State, Torque};
use adrc_ipc::channel::Inbox;
use adrc_ipc::service::{Progress, Stream};
use adrc_ipc::LoopNode;
use anyhow::Result;

use crate::forge::Sample;

/// How long the injector sleeps between polls of its queues.
pub(crate) const POLL: Duration = Duration::from_micros(200);

/// The newest sample of a stream that passed the admission rules of the processes. The
/// injector's own samples come back on its subscriber too; they are never templates: the gate
/// refuses every kind but the duplicate, which equals its original.
pub(crate) struct Newest<T> {
    gate: TickGate,
    pub(crate) sample: Option<T>,
}

impl<T: Sample> Newest<T> {
    fn new() -> Self {
        Newest {
            gate: TickGate::new(),
            sample: None,
        }
    }

    /// Takes what `inbox` holds; returns how many new samples were admitted.
    fn drain(&mut self, inbox: &Inbox<T>) -> Result<usize> {
        let mut admitted = 0;
        inbox.drain(|s| {
            let h = *s.header();
            if !matches!(
                self.gate.admit(h.epoch, h.tick, s.finite()),
                Verdict::Reject(_)
            ) {
                self.sample = Some(s);
                admitted += 1;
            }
        })?;
        Ok(admitted)
    }
}

/// A process that reads a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Reader {
    Plant,
    Controller,
    Observer,
    Monitor,
}

impl Reader {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Reader::Plant => "plant",
            Reader::Controller => "controller",
            Reader::Observer => "observer",
            Reader::Monitor => "monitor",
        }
    }
}

/// The loop as the injector sees it: the newest real sample of every stream and the monitor's
/// progress.
pub(crate) struct Watch {
    states: Inbox<State>,
    torques: Inbox<Torque>,
    estimates: Inbox<Estimate>,
    progress: Inbox<Progress>,
    pub(crate) state: Newest<State>,
    pub(crate) torque: Newest<Torque>,
    pub(crate) estimate: Newest<Estimate>,
    /// The monitor's last recorded (epoch, tick).
    recorded: Option<(u64, u64)>,
}

impl Watch {
    pub(crate) fn new(node: &LoopNode) -> Result<Watch> {
        Ok(Watch {
            states: node.inbox::<State>(Stream::State, 16, false)?,
            torques: node.inbox::<Torque>(Stream::Torque, 16, false)?,
            estimates: node.inbox::<Estimate>(Stream::Estimate, 16, false)?,
            progress: node.inbox::<Progress>(Stream::Progress, 1, false)?,
            state: Newest::new(),
            torque: Newest::new(),
            estimate: Newest::new(),
            recorded: None,
        })
    }

    /// Takes everything queued; true when something new arrived.
    pub(crate) fn poll(&mut self) -> Result<bool> {
        let mut new = self.state.drain(&self.states)?
            + self.torque.drain(&self.torques)?
            + self.estimate.drain(&self.estimates)?;
        let recorded = &mut self.recorded;
        self.progress.drain(|p| {
            if *recorded != Some((p.epoch, p.tick)) {
                *recorded = Some((p.epoch, p.tick));
                new += 1;
            }
        })?;
        Ok(new > 0)
    }

    /// The plant's current epoch and newest tick.
    pub(crate) fn now(&self) -> Option<(u64, u64)> {
        self.state.sample.map(|s| (s.header.epoch, s.header.tick))
    }

    /// The newest tick of a sample of the current epoch.
    pub(crate) fn tick_of(&self, h: Option<Header>) -> Option<u64> {
        let (epoch, _) = self.now()?;
        h.filter(|h| h.epoch == epoch).map(|h| h.tick)
    }

    /// The newest tick the monitor has recorded in the current epoch.
    pub(crate) fn monitor_tick(&self) -> Option<u64> {
        let (epoch, _) = self.now()?;
        self.recorded.filter(|r| r.0 == epoch).map(|r| r.1)
    }

    /// The rejections `reader` reported in its newest sample; `None` for the monitor (it
    /// publishes no count) or before its first sample.
    pub(crate) fn reported(&self, reader: Reader) -> Option<u64> {
        let h = match reader {
            Reader::Plant => self.state.sample.map(|s| s.header),
            Reader::Controller => self.torque.sample.map(|t| t.header),
            Reader::Observer => self.estimate.sample.map(|e| e.header),
            Reader::Monitor => None,
        };
        h.map(|h| u64::from(h.rejected_samples))
    }

    /// The loop has answered its newest State j: `Torque(j)` (or later: a plant stopped while
    /// publishing `State(j+1)` may have reached the controller but not the injector yet),
    /// the Estimate computed from the newest Torque, and the monitor's row j−1.
    pub(crate) fn at_rest(&self) -> Option<u64> {
        let (_, j) = self.now()?;
        let t = self.tick_of(self.torque.sample.map(|t| t.header))?;
        let e = self.tick_of(self.estimate.sample.map(|e| e.header))?;
        let m = self.monitor_tick()?;
        (t >= j && e > t && m + 1 >= j).then_some(j)
    }
}
