//! The loop's transport over iceoryx2, in one place, so that the four process shells stay
//! wiring.
//!
//! * [`clock`]: CLOCK_MONOTONIC time stamps and absolute-time sleeps;
//! * [`sched`]: CPU pinning, SCHED_FIFO and `mlockall`, each refusal a warning;
//! * [`service`]: the per-run iceoryx2 config (global prefix), node creation, and the one
//!   definition of every service's options, shared by all roles;
//! * [`channel`]: [`channel::Outbox`] / [`channel::Inbox`], a sample stream with the wait
//!   strategies of docs/design.md, Waiting and pinning, every wait bounded;
//! * [`pace`]: the `scheduled` strategy's sleep before an input is due, its due-time
//!   prediction and adaptive margin;
//! * [`shell`]: what every process binary shares: the common command-line options, config
//!   loading, the error-to-exit-code edge.
#![deny(missing_docs)]

pub mod channel;
pub mod clock;
pub mod pace;
pub mod sched;
pub mod service;
pub mod shell;

pub use service::{IpcError, LoopNode, Role};
