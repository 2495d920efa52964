//! The samples: what the injector can corrupt and how it makes the malformed copy of a real
//! sample. Apart from the publishing so that what a bad sample is stays in one place.

use adrc_common::sample::{Estimate, Header, State, Torque};
use adrc_ipc::clock::monotonic_ns;
use iceoryx2::prelude::*;

use crate::watch::Watch;

/// How far below the newest tick an out-of-order sample is.
const OUT_OF_ORDER_BY: u64 = 5;

/// One kind of bad sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Nan = 0,
    OutOfOrder = 1,
    WrongEpoch = 2,
    FutureEpoch = 3,
    Duplicate = 4,
}

/// A sample kind the injector can corrupt.
pub(crate) trait Sample: std::fmt::Debug + Copy + ZeroCopySend + 'static {
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
    fn finite(&self) -> bool;
    /// Every float of the sample, in layout order.
    fn floats(&mut self) -> Vec<&mut f64>;
    /// The newest real sample of this stream.
    fn newest(watch: &Watch) -> Option<Self>;
}

impl Sample for State {
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn finite(&self) -> bool {
        self.is_finite()
    }
    fn floats(&mut self) -> Vec<&mut f64> {
        std::iter::once(&mut self.t_s)
            .chain(self.q.iter_mut())
            .chain(self.omega_rad_s.iter_mut())
            .chain(self.applied_torque_nm.iter_mut())
            .chain(self.disturbance_nm.iter_mut())
            .chain(self.true_q.iter_mut())
            .chain(self.true_omega_rad_s.iter_mut())
            .collect()
    }
    fn newest(watch: &Watch) -> Option<Self> {
        watch.state.sample
    }
}

impl Sample for Torque {
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn finite(&self) -> bool {
        self.is_finite()
    }
    fn floats(&mut self) -> Vec<&mut f64> {
        self.torque_nm
            .iter_mut()
            .chain(self.q_d.iter_mut())
            .chain(self.omega_d_rad_s.iter_mut())
            .chain(self.q_err.iter_mut())
            .chain(self.omega_e_rad_s.iter_mut())
            .chain(self.zeta_hat_nm.iter_mut())
            .collect()
    }
    fn newest(watch: &Watch) -> Option<Self> {
        watch.torque.sample
    }
}

impl Sample for Estimate {
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn finite(&self) -> bool {
        self.is_finite()
    }
    fn floats(&mut self) -> Vec<&mut f64> {
        self.zeta_hat_nm
            .iter_mut()
            .chain(self.eta2.iter_mut())
            .chain(self.omega_e_hat_rad_s.iter_mut())
            .collect()
    }
    fn newest(watch: &Watch) -> Option<Self> {
        watch.estimate.sample
    }
}

/// NaN, +Inf, −Inf for `which` = 0, 1, 2 (mod 3).
fn non_finite(which: u64) -> f64 {
    match which % 3 {
        0 => f64::NAN,
        1 => f64::INFINITY,
        _ => f64::NEG_INFINITY,
    }
}

/// Poisons one float of `s`: over 3·F samples (F floats) every field gets NaN, +Inf and −Inf.
fn poison<T: Sample>(s: &mut T, n: u64) {
    let mut fields = s.floats();
    let f = fields.len() as u64;
    *fields[(n % f) as usize] = non_finite(n + n / f);
}

/// The malformed copy of `template`: `n` is the how-manyth sample of this kind (it varies the
/// poison), `seen` the newest tick every reader has accepted (the monitor's progress).
pub(crate) fn corrupt<T: Sample>(template: T, kind: Kind, n: u64, seen: u64) -> T {
    let mut s = template;
    let h = *template.header();
    match kind {
        Kind::Nan => {
            s.header_mut().tick = h.tick + 1;
            poison(&mut s, n);
        }
        Kind::OutOfOrder => {
            s.header_mut().tick = h.tick.saturating_sub(OUT_OF_ORDER_BY).min(seen);
        }
        Kind::WrongEpoch => {
            s.header_mut().epoch = h.epoch.saturating_sub(1);
            s.header_mut().tick = h.tick + 1;
        }
        Kind::FutureEpoch => {
            s.header_mut().epoch = h.epoch + 1;
            s.header_mut().tick = h.tick + 1;
        }
        Kind::Duplicate => return s,
    }
    s.header_mut().publish_ns = monotonic_ns();
    s
}
