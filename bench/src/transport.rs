//! The benchmark's two transports behind one interface, [`Endpoint`]: one end of the critical
//! path, sending `Out` and receiving `In` (the plant sends `State` and receives `Torque`, the
//! controller the other way round).
//!
//! * [`Iceoryx`]: the loop's own transport, adrc-ipc's [`LoopNode`], [`Outbox`] and [`Inbox`],
//!   exactly what the plant and controller binaries use (wait strategies included);
//! * [`Uds`]: a benchmark-only transport over a connected pair of Unix datagram sockets
//!   (abstract addresses: nothing on the file system), carrying the samples' bytes, with the
//!   same four wait strategies: `block` sleeps in `ppoll(2)` until the socket is readable,
//!   `spin` and `yield` poll a non-blocking `recv(2)`, `hybrid` spins a budget, then blocks.
//!
//! Every wait is bounded by its deadline and re-polls after each wake-up, as in
//! [`adrc_ipc::channel`].

use std::fmt::Debug;
use std::io::ErrorKind;
use std::os::fd::AsRawFd as _;
use std::os::linux::net::SocketAddrExt as _;
use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::{Duration, Instant};

use adrc_common::config::{Config, WaitStrategy};
use adrc_common::sample::{State, Torque};
use adrc_ipc::channel::{Inbox, Outbox};
use adrc_ipc::clock::monotonic_ns;
use adrc_ipc::sched::yield_now;
use adrc_ipc::service::Stream;
use adrc_ipc::{LoopNode, Role};
use anyhow::{bail, Context, Result};
use iceoryx2::prelude::ZeroCopySend;

/// The longest a blocking wait sleeps before re-checking (as in adrc-ipc).
const MAX_BLOCK_NS: u64 = 50_000_000;

/// One end of the critical path.
pub trait Endpoint<Out, In> {
    /// Publishes `sample` to the peer.
    fn send(&mut self, sample: &Out) -> Result<()>;
    /// The oldest sample from the peer, waiting with `wait` until the CLOCK_MONOTONIC time
    /// `deadline_ns` at most; `None` when nothing came.
    fn recv_until(
        &mut self,
        wait: WaitStrategy,
        spin_budget_ns: u64,
        deadline_ns: u64,
    ) -> Result<Option<In>>;
    /// True once the peer can receive what [`Endpoint::send`] sends.
    fn peer_connected(&self) -> bool;
    /// True once SIGINT/SIGTERM asked this process to stop.
    fn termination_requested(&self) -> bool;
}

// ---------------------------------------------------------------------------------------------
// iceoryx2

/// The iceoryx2 end: the loop's node, outbox and inbox.
#[derive(Debug)]
pub struct Iceoryx<Out, In>
where
    Out: Debug + Copy + ZeroCopySend + 'static,
    In: Debug + Copy + ZeroCopySend + 'static,
{
    outbox: Outbox<Out>,
    inbox: Inbox<In>,
    // Declared last: the ports are dropped before the node.
    node: LoopNode,
}

impl Iceoryx<State, Torque> {
    /// The plant's end, as the plant binary opens it (it notifies State when the controller
    /// blocks, and listens on Torque when it blocks itself; both sides wait alike here).
    pub fn plant(prefix: &str, config: &Config, wait: WaitStrategy) -> Result<Self> {
        let node = LoopNode::new(prefix, Role::Plant, config)?;
        let events = wait.needs_notification();
        let outbox = node.outbox::<State>(Stream::State, events)?;
        let inbox = node.inbox::<Torque>(Stream::Torque, 8, events)?;
        Ok(Iceoryx {
            outbox,
            inbox,
            node,
        })
    }
}

impl Iceoryx<Torque, State> {
    /// The controller's end, as the controller binary opens it (newest State only).
    pub fn controller(prefix: &str, config: &Config, wait: WaitStrategy) -> Result<Self> {
        let node = LoopNode::new(prefix, Role::Controller, config)?;
        let events = wait.needs_notification();
        let inbox = node.inbox::<State>(Stream::State, 1, events)?;
        let outbox = node.outbox::<Torque>(Stream::Torque, events)?;
        Ok(Iceoryx {
            outbox,
            inbox,
            node,
        })
    }
}

impl<Out, In> Endpoint<Out, In> for Iceoryx<Out, In>
where
    Out: Debug + Copy + ZeroCopySend + 'static,
    In: Debug + Copy + ZeroCopySend + 'static,
{
    fn send(&mut self, sample: &Out) -> Result<()> {
        self.outbox.send(sample)?;
        Ok(())
    }

    fn recv_until(
        &mut self,
        wait: WaitStrategy,
        spin_budget_ns: u64,
        deadline_ns: u64,
    ) -> Result<Option<In>> {
        Ok(self
            .inbox
            .recv_until(wait, spin_budget_ns, deadline_ns, Some)?)
    }

    fn peer_connected(&self) -> bool {
        self.outbox.subscribers() > 0
    }

    fn termination_requested(&self) -> bool {
        self.node.termination_requested()
    }
}

// ---------------------------------------------------------------------------------------------
// Unix domain sockets

/// A sample whose bytes can be sent as they are.
///
/// # Safety
/// The type must be `#[repr(C)]`, contain no padding (every byte is initialised) and accept
/// every bit pattern (only integers and floats).
pub unsafe trait Wire: Copy + Default {}

// SAFETY: `State` is #[repr(C)] and made of u64/f64 fields and arrays of them, plus the Header
// (three u64 and two u32: 32 bytes, no padding); its size equals the sum of its fields' (unit
// test below), so it has no padding, and any bit pattern is a valid u64/u32/f64.
unsafe impl Wire for State {}
// SAFETY: as for State: u64/f64 fields and arrays, the Header, then two u32 (`law` and
// `reserved`, which exists to keep the layout free of padding); size = sum of fields (test).
unsafe impl Wire for Torque {}

fn as_bytes<T: Wire>(sample: &T) -> &[u8] {
    // SAFETY: `T: Wire` has no padding, so all size_of::<T>() bytes are initialised; the
    // slice borrows `sample` and lives no longer.
    unsafe { std::slice::from_raw_parts((sample as *const T).cast::<u8>(), size_of::<T>()) }
}

fn from_bytes<T: Wire>(bytes: &[u8]) -> Option<T> {
    if bytes.len() != size_of::<T>() {
        return None;
    }
    let mut out = T::default();
    // SAFETY: the lengths match, the regions do not overlap, and `T: Wire` accepts any bytes.
    unsafe {
        std::ptr::copy_nonoverlapping(
            bytes.as_ptr(),
            (&mut out as *mut T).cast::<u8>(),
            size_of::<T>(),
        )
    };
    Some(out)
}

/// The abstract socket name of one side of a run.
fn socket_name(prefix: &str, side: &str) -> String {
    format!("adrc-bench/{prefix}/{side}")
}

/// The Unix-domain-socket end: a non-blocking datagram socket connected to the peer's.
#[derive(Debug)]
pub struct Uds<Out, In> {
    socket: UnixDatagram,
    buffer: Vec<u8>,
    dropped: u64,
    _types: std::marker::PhantomData<(Out, In)>,
}

impl<Out: Wire, In: Wire> Uds<Out, In> {
    /// Binds `<prefix>/<me>` and connects to `<prefix>/<peer>` (retrying until the peer has
    /// bound its socket, at most `timeout`).
    pub fn new(prefix: &str, me: &str, peer: &str, timeout: Duration) -> Result<Self> {
        let own = SocketAddr::from_abstract_name(socket_name(prefix, me).as_bytes())?;
        let socket = UnixDatagram::bind_addr(&own)
            .with_context(|| format!("binding the socket {}", socket_name(prefix, me)))?;
        let theirs = SocketAddr::from_abstract_name(socket_name(prefix, peer).as_bytes())?;
        let deadline = Instant::now() + timeout;
        loop {
            match socket.connect_addr(&theirs) {
                Ok(()) => break,
                Err(e) if Instant::now() < deadline => {
                    let _ = e;
                    if crate::child::interrupted() {
                        bail!("interrupted while connecting");
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(e) => {
                    return Err(e).with_context(|| {
                        format!(
                            "the peer socket {} did not appear within {timeout:?}",
                            socket_name(prefix, peer)
                        )
                    })
                }
            }
        }
        socket.set_nonblocking(true)?;
        Ok(Uds {
            socket,
            buffer: vec![0; size_of::<In>().max(size_of::<Out>()) + 64],
            dropped: 0,
            _types: std::marker::PhantomData,
        })
    }

    fn try_recv(&mut self) -> Result<Option<In>> {
        match self.socket.recv(&mut self.buffer) {
            Ok(n) => match from_bytes::<In>(&self.buffer[..n]) {
                Some(s) => Ok(Some(s)),
                None => bail!(
                    "received a datagram of {n} bytes, expected {}",
                    size_of::<In>()
                ),
            },
            Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted => {
                Ok(None)
            }
            Err(e) => Err(e).context("receiving from the socket"),
        }
    }

    /// Sleeps until the socket is readable or `timeout_ns` passed (or a signal came).
    fn block(&self, timeout_ns: u64) -> Result<()> {
        let mut fds = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
        let rc = unsafe { libc::ppoll(&mut fds, 1, &ts, std::ptr::null()) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::EINTR) {
                return Err(e).context("ppoll on the socket");
            }
        }
        Ok(())
    }

    /// Samples dropped because the peer's receive buffer was full.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

impl<Out: Wire, In: Wire> Endpoint<Out, In> for Uds<Out, In> {
    fn send(&mut self, sample: &Out) -> Result<()> {
        match self.socket.send(as_bytes(sample)) {
            Ok(_) => Ok(()),
            // A full queue at a stalled peer: drop, as iceoryx2's safe overflow does; a peer that
            // has already finished (a late answer to its last tick): drop too.
            Err(e)
                if e.kind() == ErrorKind::WouldBlock
                    || e.kind() == ErrorKind::ConnectionRefused =>
            {
                self.dropped += 1;
                Ok(())
            }
            Err(e) => Err(e).context("sending on the socket"),
        }
    }

    fn recv_until(
        &mut self,
        wait: WaitStrategy,
        spin_budget_ns: u64,
        deadline_ns: u64,
    ) -> Result<Option<In>> {
        let started = monotonic_ns();
        loop {
            if let Some(s) = self.try_recv()? {
                return Ok(Some(s));
            }
            let now = monotonic_ns();
            if now >= deadline_ns {
                return Ok(None);
            }
            let wait = match wait {
                WaitStrategy::Hybrid if now - started < spin_budget_ns => WaitStrategy::Spin,
                WaitStrategy::Hybrid => WaitStrategy::Block,
                w => w,
            };
            match wait {
                WaitStrategy::Spin => std::hint::spin_loop(),
                WaitStrategy::Block | WaitStrategy::Hybrid => {
                    self.block((deadline_ns - now).min(MAX_BLOCK_NS))?
                }
                // `scheduled` polls after sleeping to its input's due time; this loop has no
                // schedule to learn, so it polls from the start, as `yield`.
                WaitStrategy::Yield | WaitStrategy::Scheduled => yield_now(),
            }
        }
    }

    fn peer_connected(&self) -> bool {
        true
    }

    fn termination_requested(&self) -> bool {
        crate::child::interrupted()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_samples_have_no_padding() {
        // Header: tick, epoch, publish_ns (u64) + flags, rejected_samples (u32).
        let header = 3 * 8 + 2 * 4;
        assert_eq!(size_of::<adrc_common::sample::Header>(), header);
        // State: header, t_s, q[4], ω[3], applied[3], Γ_d[3], two u64, true q[4], true ω[3].
        assert_eq!(
            size_of::<State>(),
            header + 8 * (1 + 4 + 3 + 3 + 3 + 2 + 4 + 3)
        );
        // Torque: header, Γ[3], q_d[4], ω_d[3], q̃[4], ω_e[3], ζ̂[3], four u64, two u32.
        assert_eq!(
            size_of::<Torque>(),
            header + 8 * (3 + 4 + 3 + 4 + 3 + 3 + 4) + 2 * 4
        );
    }

    #[test]
    fn bytes_round_trip() {
        let mut s = State::default();
        s.header.tick = 42;
        s.q = [1.0, -0.5, 0.25, f64::MIN_POSITIVE];
        s.tick_lateness_ns = u64::MAX;
        assert_eq!(from_bytes::<State>(as_bytes(&s)), Some(s));
        assert_eq!(from_bytes::<State>(&as_bytes(&s)[1..]), None);
    }

    #[test]
    fn a_socket_pair_carries_samples_both_ways() {
        let prefix = format!("unit-{}", std::process::id());
        let (tx, rx) = std::sync::mpsc::channel();
        let p = prefix.clone();
        let peer = std::thread::spawn(move || {
            let mut c: Uds<Torque, State> =
                Uds::new(&p, "controller", "plant", Duration::from_secs(5)).unwrap();
            tx.send(()).unwrap();
            let s = c
                .recv_until(WaitStrategy::Block, 0, monotonic_ns() + 5_000_000_000)
                .unwrap()
                .expect("a state");
            let mut t = Torque::default();
            t.header.tick = s.header.tick;
            c.send(&t).unwrap();
        });
        let mut plant: Uds<State, Torque> =
            Uds::new(&prefix, "plant", "controller", Duration::from_secs(5)).unwrap();
        rx.recv().unwrap();
        let mut s = State::default();
        s.header.tick = 7;
        plant.send(&s).unwrap();
        let t = plant
            .recv_until(WaitStrategy::Hybrid, 1000, monotonic_ns() + 5_000_000_000)
            .unwrap()
            .expect("a torque");
        assert_eq!(t.header.tick, 7);
        peer.join().unwrap();
        // Nothing more: a poll returns at the deadline.
        assert!(plant
            .recv_until(WaitStrategy::Yield, 0, monotonic_ns() + 1_000_000)
            .unwrap()
            .is_none());
    }
}
