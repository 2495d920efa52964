//! One sample stream: [`Outbox`] publishes, [`Inbox`] receives with a wait strategy.
//!
//! Every wait is bounded by a deadline, and after every wake-up the subscriber is polled again:
//! a lost wake-up costs at most one wait slice, never a hang (docs/design.md, Waiting and pinning).

use std::cell::Cell;
use std::fmt::Debug;
use std::time::Duration;

use adrc_common::config::WaitStrategy;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::port_factory::PortFactory as _;

use crate::clock::monotonic_ns;
use crate::sched::yield_now;
use crate::service::{iox, IpcError, Role};

/// The longest a blocking wait sleeps before re-checking, ns: bounds a lost wake-up and lets the
/// caller notice a termination request.
const MAX_BLOCK_NS: u64 = 50_000_000;
/// Poll interval of a block-strategy wait without an event listener (an idle process whose
/// publisher does not notify), ns: the first sample after a pause is seen within this.
const IDLE_POLL_NS: u64 = 100_000;
/// After this long of sleeping polls that found no sample (so ~1.1 s after the last one, with
/// [`IDLE_AFTER_NS`]), the polls are [`DEEP_IDLE_POLL_NS`] apart:
/// each poll is a timer wake-up (≈ 15 µs of CPU on this VM), so 100 µs polls cost 11–17 % of a
/// core, 400 µs ones 5–8 % (tests/tests/faults.rs measures both).
const DEEP_IDLE_AFTER_NS: u64 = 1_000_000_000;
/// Poll interval once deeply idle, ns: under the plant's default deadline (h/2 = 0.5 ms at
/// 1 kHz), so that even then a returning plant's first State is answered before the next one.
const DEEP_IDLE_POLL_NS: u64 = 400_000;

/// After this long without input a process stops spinning or yielding and sleeps between
/// polls instead (docs/design.md, Faults: controller and observer wait with bounded CPU while the plant is
/// gone). The first sample after the pause is still seen within 0.1 ms (0.4 ms after ~1.1 s).
pub const IDLE_AFTER_NS: u64 = 100_000_000;

/// The strategy to wait with, given when the last input arrived: the configured one, or
/// [`WaitStrategy::Block`] once idle for [`IDLE_AFTER_NS`].
#[must_use]
pub fn idle_aware(configured: WaitStrategy, last_input_ns: u64) -> WaitStrategy {
    if monotonic_ns().saturating_sub(last_input_ns) > IDLE_AFTER_NS {
        WaitStrategy::Block
    } else {
        configured
    }
}

/// The publishing end of a stream.
#[derive(Debug)]
pub struct Outbox<T: Debug + Copy + ZeroCopySend + 'static> {
    service: PortFactory<ipc::Service, T, ()>,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Option<Notifier<ipc::Service>>,
}

impl<T: Debug + Copy + ZeroCopySend + 'static> Outbox<T> {
    pub(crate) fn new(
        service: PortFactory<ipc::Service, T, ()>,
        publisher: Publisher<ipc::Service, T, ()>,
        notifier: Option<Notifier<ipc::Service>>,
    ) -> Self {
        Outbox {
            service,
            publisher,
            notifier,
        }
    }

    /// Publishes a copy of `sample` (then notifies blocked subscribers); returns how many
    /// subscribers it reached.
    pub fn send(&self, sample: &T) -> Result<usize, IpcError> {
        let n = self
            .publisher
            .send_copy(*sample)
            .map_err(|e| iox("sending a sample", e))?;
        if let Some(notifier) = &self.notifier {
            notifier.notify().map_err(|e| iox("notifying", e))?;
        }
        Ok(n)
    }

    /// Connects the subscribers that came since the last send (a restarted peer) now, rather
    /// than inside the next [`Outbox::send`]. The loop calls it after its tick's work: a
    /// connection maps the peer's segment, ~0.1–1 ms here, which inside the send delayed that
    /// tick's State (a deadline miss at every restart of a controller). Costs a counter
    /// compare when nothing changed.
    ///
    /// # Errors
    /// When a new connection cannot be made.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        use iceoryx2::port::update_connections::UpdateConnections as _;
        self.publisher
            .update_connections()
            .map_err(|e| iox("connecting new subscribers", e))
    }

    /// Subscribers currently connected to the stream.
    #[must_use]
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Waits, polling every millisecond, until every role of `wanted` subscribes to the stream
    /// or the CLOCK_MONOTONIC time `deadline_ns` passes, and returns the roles still missing
    /// (none: all are there); `None` as soon as `stop()` holds (a termination request, which
    /// is reported once).
    pub fn wait_for_subscribers(
        &self,
        wanted: &[Role],
        deadline_ns: u64,
        mut stop: impl FnMut() -> bool,
    ) -> Option<Vec<Role>> {
        loop {
            if stop() {
                return None;
            }
            let missing = self.missing_subscribers(wanted);
            if missing.is_empty() || monotonic_ns() > deadline_ns {
                return Some(missing);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The roles of `wanted` that have no subscriber on the stream yet. Counting ports is not
    /// enough: another subscriber (a test's injector, a `adrc-shm` probe) would stand in for a
    /// role that has not connected.
    #[must_use]
    pub fn missing_subscribers(&self, wanted: &[Role]) -> Vec<Role> {
        let mut present = Vec::new();
        self.service.dynamic_config().list_subscribers(|d| {
            present.push(d.subscriber_name.to_string());
            CallbackProgression::Continue
        });
        wanted
            .iter()
            .copied()
            .filter(|r| !present.iter().any(|p| p == r.name()))
            .collect()
    }
}

/// The subscribing end of a stream.
#[derive(Debug)]
pub struct Inbox<T: Debug + Copy + ZeroCopySend + 'static> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Option<Listener<ipc::Service>>,
    /// Samples received so far (a counter, so that receiving costs no clock read).
    received: Cell<u64>,
    /// `received` when a sleeping poll first found nothing new, and when that was (ns): how
    /// long the inbox has been idle, measured only while it is.
    idle_since: Cell<(u64, u64)>,
}

impl<T: Debug + Copy + ZeroCopySend + 'static> Inbox<T> {
    /// Connects the publishers that came since the last receive (a restarted peer) now, as
    /// [`Outbox::update_connections`] does for subscribers.
    ///
    /// # Errors
    /// When a new connection cannot be made.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        use iceoryx2::port::update_connections::UpdateConnections as _;
        self.subscriber
            .update_connections()
            .map_err(|e| iox("connecting new publishers", e))
    }

    pub(crate) fn new(
        subscriber: Subscriber<ipc::Service, T, ()>,
        listener: Option<Listener<ipc::Service>>,
    ) -> Self {
        Inbox {
            subscriber,
            listener,
            received: Cell::new(0),
            idle_since: Cell::new((0, monotonic_ns())),
        }
    }

    /// The oldest queued sample, if any; never blocks.
    pub fn try_recv(&self) -> Result<Option<T>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => {
                self.received.set(self.received.get() + 1);
                Ok(Some(*sample.payload()))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(iox("receiving a sample", e)),
        }
    }

    /// Passes every queued sample to `f`, oldest first; returns how many there were.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<usize, IpcError> {
        let mut n = 0;
        while let Some(s) = self.try_recv()? {
            f(s);
            n += 1;
        }
        Ok(n)
    }

    /// Whether a sample is queued (connecting to new publishers first, which is when a
    /// publisher's history is delivered).
    pub fn has_samples(&self) -> Result<bool, IpcError> {
        self.subscriber
            .has_samples()
            .map_err(|e| iox("checking for samples", e))
    }

    /// Passes at most `max` queued samples to `f`, oldest first; returns how many there were
    /// (fewer than `max`: the queue is empty).
    pub fn drain_up_to(&self, max: usize, mut f: impl FnMut(T)) -> Result<usize, IpcError> {
        let mut n = 0;
        while n < max {
            let Some(s) = self.try_recv()? else { break };
            f(s);
            n += 1;
        }
        Ok(n)
    }

    /// Receives until `accept` returns `Some` or the CLOCK_MONOTONIC time `deadline_ns` passes,
    /// waiting between polls with `strategy`. Samples `accept` declines are consumed.
    pub fn recv_until<R>(
        &self,
        strategy: WaitStrategy,
        spin_budget_ns: u64,
        deadline_ns: u64,
        mut accept: impl FnMut(T) -> Option<R>,
    ) -> Result<Option<R>, IpcError> {
        let started = monotonic_ns();
        loop {
            while let Some(sample) = self.try_recv()? {
                if let Some(r) = accept(sample) {
                    return Ok(Some(r));
                }
            }
            let now = monotonic_ns();
            if now >= deadline_ns {
                return Ok(None);
            }
            let strategy = match strategy {
                WaitStrategy::Hybrid if now - started < spin_budget_ns => WaitStrategy::Spin,
                WaitStrategy::Hybrid => WaitStrategy::Block,
                s => s,
            };
            match strategy {
                WaitStrategy::Spin => std::hint::spin_loop(),
                // A scheduled wait has slept already (adrc_ipc::pace): it polls from here.
                WaitStrategy::Yield | WaitStrategy::Scheduled => yield_now(),
                WaitStrategy::Block | WaitStrategy::Hybrid => {
                    self.block((deadline_ns - now).min(MAX_BLOCK_NS))?
                }
            }
        }
    }

    fn block(&self, timeout_ns: u64) -> Result<(), IpcError> {
        match &self.listener {
            Some(l) => match l.timed_wait(|_| {}, Duration::from_nanos(timeout_ns)) {
                // A signal interrupts the wait; the caller checks for termination.
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
                Err(e) => Err(iox("waiting on an event", e)),
            },
            // No listener (the publisher does not notify): sleep a slice instead of spinning.
            None => {
                let now = monotonic_ns();
                let (count, since) = self.idle_since.get();
                let idle_ns = if count == self.received.get() {
                    now.saturating_sub(since)
                } else {
                    self.idle_since.set((self.received.get(), now));
                    0
                };
                let poll_ns = if idle_ns > DEEP_IDLE_AFTER_NS {
                    DEEP_IDLE_POLL_NS
                } else {
                    IDLE_POLL_NS
                };
                std::thread::sleep(Duration::from_nanos(timeout_ns.min(poll_ns)));
                Ok(())
            }
        }
    }
}
