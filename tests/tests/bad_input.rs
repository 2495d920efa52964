//! Bad input everywhere (issue 4, docs/design.md, Faults): malformed samples injected into a running loop are
//! rejected, counted and never applied; a sample layout of another version is refused at
//! connect; unreadable, malformed and out-of-range config files give one clear error each and
//! leave nothing behind; a second process of a role already running on the prefix is refused.
//!
//! The malformed samples come from `adrc-inject` (tests/src/bin/adrc-inject/), a test-only
//! node that joins the run without a role lock and publishes corrupted copies of the newest
//! real sample of one stream. Kinds (see the injector for what each means to a reader): `nan`
//! (NaN, +Inf, −Inf in every float field in turn), `out-of-order` (5 ticks back, a tick every
//! reader has already accepted), `wrong-epoch` (the epoch before the current one),
//! `future-epoch` (an epoch after the current one that no plant restart started), `duplicate`
//! (an exact copy).
//!
//! Readers per stream: `State` → controller, monitor; `Torque` → plant, observer, monitor;
//! `Estimate` → controller, monitor.
//!
//! **Never applied, shown by the trajectory** (lockstep, one test per stream and kind): the
//! injector stops the lockstep plant at [`LOCKSTEP_COUNT`] ticks of the run, waits until the
//! loop has answered the newest State, publishes one bad sample and lets the plant go on. A
//! lockstep run is bit-identical to `sim`, so `ticks.csv` must equal `sim`'s byte for byte
//! (as must the trajectory fields of `summary.json`): a bad sample that any reader applied
//! (or that made it lose a real one) changes some row. And `rejected_by` is exact:
//! [`LOCKSTEP_COUNT`] for every reader of the stream, 0 for every other process — a reader
//! that applied a sample but counted it, that counted one twice, or a bad sample that slipped
//! through one process and was then counted by another (a State answered by a Torque the plant
//! refuses) shows as a wrong number.
//!
//! **Realtime smoke** (one test per stream, the five kinds in turn): the realtime paths of the
//! readers, with the injector publishing mid-tick, [`REALTIME_COUNT`] samples 2 ticks apart.
//! `rejected_by` is exact for the controller, the observer and the monitor; the plant also
//! refuses (and counts) every real torque that came after its deadline, so its count is
//! bounded by the deadline misses (see [`realtime_injection`]). Realtime has no reference
//! trajectory: the run must complete normally and keep control, with no NaN and no torque
//! beyond Γ̄ anywhere.

#[path = "bad_input/bad_config.rs"]
mod bad_config;
#[path = "bad_input/harness.rs"]
mod harness;
#[path = "bad_input/lockstep.rs"]
mod lockstep;
#[path = "bad_input/other_layout.rs"]
mod other_layout;
#[path = "bad_input/realtime.rs"]
mod realtime;
#[path = "bad_input/refused_starts.rs"]
mod refused_starts;
mod support;
