//! `--other-layout`: holding `<prefix>/state` with a sample type of another layout version, for
//! the test that the real binaries refuse to connect. Apart from the injection: it publishes
//! nothing and needs no running loop.

use std::io::Write as _;
use std::time::{Duration, Instant};

use adrc_common::sample::Header;
use adrc_ipc::service::Stream;
use adrc_ipc::LoopNode;
use anyhow::{bail, Context, Result};
use iceoryx2::prelude::*;

use crate::cli::{Args, StreamArg};

/// A `State` of another layout version: same service name, another type name and size.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("adrc_loop::State.v3")]
struct StateV3 {
    header: Header,
    t_s: f64,
    q: [f64; 4],
    omega_rad_s: [f64; 3],
    applied_torque_nm: [f64; 3],
    disturbance_nm: [f64; 3],
    /// What made it another version: a field the real layout does not have.
    thrust_n: f64,
    prev_loop_latency_ns: u64,
    tick_lateness_ns: u64,
}

pub(crate) fn hold_other(node: &LoopNode, args: &Args) -> Result<()> {
    if args.stream != StreamArg::State {
        bail!("--other-layout is implemented for --stream state only");
    }
    let service = format!("{}/state", args.prefix);
    let _out = node
        .outbox::<StateV3>(Stream::State, false)
        .with_context(|| format!("creating {service} with layout adrc_loop::State.v3"))?;
    println!(
        "adrc-inject: holding {service} with layout adrc_loop::State.v3 ({} bytes)",
        std::mem::size_of::<StateV3>()
    );
    std::io::stdout().flush()?;
    let until = args
        .hold_s
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    while !node.termination_requested() {
        if until.is_some_and(|u| Instant::now() >= u) {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}
