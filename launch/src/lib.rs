//! The loop's process set: what it is ([`set`], `config/processes.toml`), how its processes
//! are started, watched, restarted and stopped ([`supervisor`], [`child`]), the faults injected
//! into it ([`fault`]), and one supervised run from start to end ([`launch`], the
//! `adrc-launch` binary behind `scripts/launch.sh`).
//!
//! The launcher, the benchmark and the system tests all start the set through this crate, so
//! the order, the arguments, the restart rules and the clean-up exist once.

pub mod child;
pub mod fault;
pub mod follow;
pub mod guard;
pub mod launch;
pub mod set;
pub mod signals;
pub mod supervisor;
