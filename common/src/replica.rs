//! Hot standby: two replicas of a role publish the same samples, and their consumer takes each
//! tick's sample from the one that serves (docs/design.md, Hot standby).
//!
//! The controller's laws and the ESO are deterministic: fed the same samples, two replicas
//! compute the same bits. So a consumer (the plant for `Torque`, the controller for
//! `Estimate`) can take tick k from the serving replica and, when that one has nothing valid
//! for k, from the other, with no visible jump — if the other is *in sync*: its outputs equal
//! the served ones bit for bit, tick after tick. [`Standby`] is that choice, pure (no clock
//! reads, no IPC), one per consumer and stream:
//!
//! * every valid sample is [`Standby::offer`]ed as it arrives;
//! * [`Standby::choice`] says which replica's sample for tick k to apply now, if any: the
//!   serving one's as soon as it is there; the other's only once the consumer has given up
//!   on the serving one (its deadline, or the failover timeout in lockstep) and only if the
//!   other is in sync;
//! * [`Standby::take`] applies it; taking the other's is a *failover*: it serves from then on.
//!
//! No ping-pong: a replica serves until it fails, and a replica that failed (or joined late)
//! is used again only after [`SYNC_TICKS`] consecutive ticks of bit-identical output.
//! Without a standby the same code runs with one replica, which then always serves.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::flags;
use crate::sample::{Estimate, Torque};

/// Consecutive ticks of bit-identical output after which a replica may take over.
///
/// One tick would do for deterministic replicas fed the same samples; a few more keep a
/// replica whose inputs differed (it missed a sample, it answered with another estimate) out
/// until its outputs have agreed again for longer than one coincidence.
pub const SYNC_TICKS: u64 = 5;

/// How many ticks back the other replica's copy of an applied sample may come and still be
/// compared with it: a standby that is a few ticks behind (lockstep does not wait for it) is
/// in sync all the same. A copy that has not come by then breaks the sync.
pub const LATE_COPY_TICKS: usize = 64;

/// Which replica of a role published a sample ([`flags::REPLICA_B`]).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Replica {
    /// The first replica, the one every run has: `controller`, `observer`.
    #[default]
    A,
    /// The standby started by `--standby`: `controller-b`, `observer-b`.
    B,
}

impl Replica {
    /// Both replicas, A first.
    pub const ALL: [Replica; 2] = [Replica::A, Replica::B];

    /// The replica named by a sample's header flags.
    #[must_use]
    pub const fn of_flags(flags: u32) -> Replica {
        if flags & flags::REPLICA_B != 0 {
            Replica::B
        } else {
            Replica::A
        }
    }

    /// The header flag bit a sample of this replica carries.
    #[must_use]
    pub const fn flag(self) -> u32 {
        match self {
            Replica::A => 0,
            Replica::B => flags::REPLICA_B,
        }
    }

    /// The other replica.
    #[must_use]
    pub const fn other(self) -> Replica {
        match self {
            Replica::A => Replica::B,
            Replica::B => Replica::A,
        }
    }

    /// 0 for A, 1 for B.
    #[must_use]
    pub const fn index(self) -> usize {
        match self {
            Replica::A => 0,
            Replica::B => 1,
        }
    }

    /// What a process name adds for this replica: `""` for A, `"-b"` for B.
    #[must_use]
    pub const fn suffix(self) -> &'static str {
        match self {
            Replica::A => "",
            Replica::B => "-b",
        }
    }

    /// `a` or `b`, as the command lines and `ticks.csv` spell it.
    #[must_use]
    pub const fn letter(self) -> &'static str {
        match self {
            Replica::A => "a",
            Replica::B => "b",
        }
    }
}

impl std::str::FromStr for Replica {
    type Err = String;

    fn from_str(s: &str) -> Result<Replica, String> {
        match s {
            "a" | "A" => Ok(Replica::A),
            "b" | "B" => Ok(Replica::B),
            other => Err(format!("a replica is `a` or `b` (got `{other}`)")),
        }
    }
}

/// A sample published by replicas: its tick and replica, and whether two replicas' samples
/// carry the same output.
pub trait Replicated: Copy {
    /// The tick the sample belongs to.
    fn tick(&self) -> u64;
    /// The plant epoch it belongs to.
    fn epoch(&self) -> u64;
    /// The replica that published it.
    fn replica(&self) -> Replica;
    /// True when `self` and `other` carry the same computed output, bit for bit: every field
    /// the replica computes, not its time stamps, rejection counts or replica flags.
    fn same_output(&self, other: &Self) -> bool;
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The flags a replica computes (not who published, not who served).
const fn computed_flags(flags: u32) -> u32 {
    flags & !flags::REPLICA_BITS
}

impl Replicated for Torque {
    fn tick(&self) -> u64 {
        self.header.tick
    }

    fn epoch(&self) -> u64 {
        self.header.epoch
    }

    fn replica(&self) -> Replica {
        Replica::of_flags(self.header.flags)
    }

    fn same_output(&self, o: &Torque) -> bool {
        self.header.tick == o.header.tick
            && self.header.epoch == o.header.epoch
            && computed_flags(self.header.flags) == computed_flags(o.header.flags)
            && same_bits(&self.torque_nm, &o.torque_nm)
            && same_bits(&self.q_d, &o.q_d)
            && same_bits(&self.omega_d_rad_s, &o.omega_d_rad_s)
            && same_bits(&self.q_err, &o.q_err)
            && same_bits(&self.omega_e_rad_s, &o.omega_e_rad_s)
            && same_bits(&self.zeta_hat_nm, &o.zeta_hat_nm)
            && self.estimate_tick == o.estimate_tick
            && self.law == o.law
    }
}

impl Replicated for Estimate {
    fn tick(&self) -> u64 {
        self.header.tick
    }

    fn epoch(&self) -> u64 {
        self.header.epoch
    }

    fn replica(&self) -> Replica {
        Replica::of_flags(self.header.flags)
    }

    fn same_output(&self, o: &Estimate) -> bool {
        self.header.tick == o.header.tick
            && self.header.epoch == o.header.epoch
            && computed_flags(self.header.flags) == computed_flags(o.header.flags)
            && same_bits(&self.zeta_hat_nm, &o.zeta_hat_nm)
            && same_bits(&self.eta2, &o.eta2)
            && same_bits(&self.omega_e_hat_rad_s, &o.omega_e_hat_rad_s)
    }
}

/// What [`Standby::offer`] made of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Offered {
    /// For the tick being decided: a candidate.
    Candidate,
    /// The other replica's copy of a tick decided in the last [`LATE_COPY_TICKS`], compared
    /// with what was applied.
    LateCopy {
        /// Whether it carried the same output.
        same: bool,
    },
    /// A second sample of one replica for the same tick: ignored.
    Duplicate,
    /// For neither the current nor the last tick: the caller rejects and counts it.
    Stale,
}

/// Counts of one consumer's choices, for the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Served {
    /// Ticks served by each replica (index [`Replica::index`]).
    pub ticks: [u64; 2],
    /// Failovers: ticks at which the other replica's sample was applied because the serving
    /// one had none.
    pub failovers: u64,
    /// Late copies of the other replica that differed from the applied sample.
    pub mismatches: u64,
}

/// The choice between two replicas' samples of one stream, tick by tick (module docs).
#[derive(Debug, Clone)]
pub struct Standby<T> {
    serving: Replica,
    /// `(epoch, tick)` being decided.
    current: Option<(u64, u64)>,
    candidates: [Option<T>; 2],
    /// The samples applied at the last [`LATE_COPY_TICKS`] ticks, oldest first, each with
    /// whether the other replica's copy of it has been compared yet.
    applied: VecDeque<(T, bool)>,
    /// Consecutive ticks each replica's output equalled the applied one.
    in_sync: [u64; 2],
    served: Served,
}

impl<T: Replicated> Default for Standby<T> {
    fn default() -> Self {
        Standby::new()
    }
}

impl<T: Replicated> Standby<T> {
    /// A choice with replica A serving and B not in sync yet.
    #[must_use]
    pub fn new() -> Standby<T> {
        Standby {
            serving: Replica::A,
            current: None,
            candidates: [None, None],
            applied: VecDeque::with_capacity(LATE_COPY_TICKS + 1),
            in_sync: [0, 0],
            served: Served::default(),
        }
    }

    /// The replica that serves now.
    #[must_use]
    pub fn serving(&self) -> Replica {
        self.serving
    }

    /// Whether `replica` may serve a tick the serving replica cannot: it is the serving one,
    /// or its output equalled the applied one for the last [`SYNC_TICKS`] ticks.
    #[must_use]
    pub fn in_sync(&self, replica: Replica) -> bool {
        replica == self.serving || self.in_sync[replica.index()] >= SYNC_TICKS
    }

    /// The counts so far.
    #[must_use]
    pub fn served(&self) -> Served {
        self.served
    }

    /// Starts deciding tick `tick` of `epoch`. The other replica's copy of the tick decided
    /// last may still arrive while this one is decided (it is compared then).
    pub fn begin(&mut self, epoch: u64, tick: u64) {
        if self.current.is_some_and(|(e, _)| e != epoch) {
            // A new plant epoch: what was applied belongs to the old one.
            while !self.applied.is_empty() {
                self.forget_oldest();
            }
        }
        self.current = Some((epoch, tick));
        self.candidates = [None, None];
    }

    /// A valid sample (finite, of the current epoch: the caller checked) arrived.
    pub fn offer(&mut self, sample: T) -> Offered {
        let Some((_, k)) = self.current else {
            return Offered::Stale;
        };
        let r = sample.replica();
        if sample.tick() == k {
            let slot = &mut self.candidates[r.index()];
            if slot.is_some() {
                return Offered::Duplicate;
            }
            *slot = Some(sample);
            return Offered::Candidate;
        }
        match self
            .applied
            .iter_mut()
            .find(|(a, _)| a.tick() == sample.tick())
        {
            Some((applied, compared)) => {
                if *compared || applied.replica() == r {
                    return Offered::Duplicate;
                }
                *compared = true;
                let same = applied.same_output(&sample);
                self.note_sync(r, same);
                Offered::LateCopy { same }
            }
            None => Offered::Stale,
        }
    }

    /// Which replica's sample to apply for the current tick now: the serving one's if it is
    /// there; else, once the caller has `given_up` waiting for it, the other's if it is there
    /// and in sync; else none (wait on, or, given up, hold as without a standby).
    #[must_use]
    pub fn choice(&self, given_up: bool) -> Option<Replica> {
        let serving = self.serving;
        if self.candidates[serving.index()].is_some() {
            return Some(serving);
        }
        let other = serving.other();
        (given_up && self.candidates[other.index()].is_some() && self.in_sync(other))
            .then_some(other)
    }

    /// Whether the other replica's sample for the current tick is there, so that giving up on
    /// the serving one would fail over rather than hold.
    #[must_use]
    pub fn standby_ready(&self) -> bool {
        let other = self.serving.other();
        self.candidates[other.index()].is_some() && self.in_sync(other)
    }

    /// Applies `replica`'s sample of the current tick (as [`Self::choice`] named it) and
    /// returns it; the other replica's copy, if there, is compared with it. Taking the other
    /// replica's sample is a failover: it serves from now on, and the one that failed must
    /// get in sync again before it can take over back.
    ///
    /// # Panics
    /// If `replica` has no sample for the current tick.
    pub fn take(&mut self, replica: Replica) -> T {
        let sample = self.candidates[replica.index()]
            .take()
            .expect("take() only what choice() named");
        if replica != self.serving {
            self.in_sync[self.serving.index()] = 0;
            self.serving = replica;
            self.served.failovers += 1;
        }
        self.served.ticks[replica.index()] += 1;
        if self.applied.len() >= LATE_COPY_TICKS {
            self.forget_oldest();
        }
        let other = replica.other();
        let compared = match self.candidates[other.index()].take() {
            Some(copy) => {
                let same = sample.same_output(&copy);
                self.note_sync(other, same);
                true
            }
            None => false,
        };
        self.applied.push_back((sample, compared));
        sample
    }

    /// Drops the oldest applied sample; the other replica's copy of it that never came
    /// breaks that replica's sync.
    fn forget_oldest(&mut self) {
        if let Some((t, false)) = self.applied.pop_front() {
            self.in_sync[t.replica().other().index()] = 0;
        }
    }

    fn note_sync(&mut self, replica: Replica, same: bool) {
        let n = &mut self.in_sync[replica.index()];
        if same {
            *n += 1;
        } else {
            *n = 0;
            self.served.mismatches += 1;
        }
    }
}

/// For a consumer that takes every tick once from whichever replica's copy comes first (the
/// observer's Torque, the monitor's record): tells the other replica's copy of a tick taken
/// in the last [`LATE_COPY_TICKS`], to drop without counting it. A second sample of the
/// *same* replica for a tick is a duplicate, and a non-finite copy is bad: the caller's gate
/// rejects and counts both.
#[derive(Debug, Clone, Default)]
pub struct FirstCopy {
    /// `(epoch, tick, replica)` of the samples taken last, oldest first.
    taken: VecDeque<(u64, u64, Replica)>,
}

impl FirstCopy {
    /// Whether `sample` is the other replica's copy of a tick taken recently.
    #[must_use]
    pub fn is_other_copy<T: Replicated + Finite>(&self, sample: &T) -> bool {
        sample.finite()
            && self.taken.iter().any(|&(e, k, r)| {
                e == sample.epoch() && k == sample.tick() && r != sample.replica()
            })
    }

    /// `sample` was taken.
    pub fn taken<T: Replicated>(&mut self, sample: &T) {
        if self.taken.len() >= LATE_COPY_TICKS {
            self.taken.pop_front();
        }
        self.taken
            .push_back((sample.epoch(), sample.tick(), sample.replica()));
    }
}

/// The observer's choice of the `Torque(k)` copy to integrate when two controllers answer.
///
/// The ESO must integrate the torque the plant applies, or its estimate leaves the plant's:
/// a standby that answered with an older estimate (its observer froze) computes other bits,
/// and taking the first copy to arrive put them into the serving observer's ESO (measured in
/// realtime: |q̃_v| 1.6e-3 off `sim`'s after a 300 ms observer freeze). The plant applies the
/// copy of the replica it applied last unless it fails over, and the controllers mark that
/// copy ([`flags::FROM_SERVING`], from State(k)). So a marked copy is integrated at once; an
/// unmarked one is held until the plant's own failover would take it (`due_ns`: realtime the
/// torque deadline, lockstep [`LOCKSTEP_FAILOVER_NS`] after it came), and dropped if the
/// marked one comes first. Without a standby every copy is marked: nothing waits.
#[derive(Debug, Clone, Default)]
pub struct ServedCopy {
    held: Option<(Torque, u64)>,
    /// (epoch, tick) of the last copy integrated.
    last: Option<(u64, u64)>,
    /// (epoch, tick) of each replica's newest copy.
    newest: [Option<(u64, u64)>; 2],
}

impl ServedCopy {
    /// Takes a valid (finite) copy; passes to `integrate`, in tick order, the copies to
    /// integrate now: a held older one first, if any, then this one if it is marked. Returns
    /// false for a copy that is not newer than its replica's last of the epoch (a duplicate,
    /// or out of order: the caller counts it as rejected); the other replica's copy of a
    /// tick already integrated is dropped, uncounted.
    pub fn offer(
        &mut self,
        torque: Torque,
        due_ns: u64,
        mut integrate: impl FnMut(Torque),
    ) -> bool {
        let key = (torque.epoch(), torque.tick());
        let newest = &mut self.newest[torque.replica().index()];
        if newest.is_some_and(|(e, k)| e == key.0 && k >= key.1) {
            return false;
        }
        *newest = Some(key);
        if self.last.is_some_and(|(e, k)| e == key.0 && k >= key.1) {
            return true;
        }
        if let Some((held, _)) = self.held {
            let held_key = (held.epoch(), held.tick());
            if held_key == key && torque.header.flags & flags::FROM_SERVING == 0 {
                return true;
            }
            if held_key != key {
                // The next tick's copy came: the held one's tick is over, and no marked copy
                // of it came (this is what the plant applied after its failover).
                self.held = None;
                self.last = Some(held_key);
                integrate(held);
            } else {
                self.held = None;
            }
        }
        if torque.header.flags & flags::FROM_SERVING != 0 {
            self.last = Some(key);
            integrate(torque);
        } else {
            self.held = Some((torque, due_ns));
        }
        true
    }

    /// When the held copy is due, if one is held.
    #[must_use]
    pub fn due_ns(&self) -> Option<u64> {
        self.held.map(|(_, due)| due)
    }

    /// The held copy, once `now_ns` has reached its due time: the serving replica's copy did
    /// not come in time, so the plant took this one.
    pub fn take_due(&mut self, now_ns: u64) -> Option<Torque> {
        let (torque, due) = self.held?;
        if now_ns < due {
            return None;
        }
        self.held = None;
        self.last = Some((torque.epoch(), torque.tick()));
        Some(torque)
    }
}

/// Lockstep: how long the plant, and so the observer, waits for the serving controller's
/// `Torque(k)` once the standby's has come before taking the standby's (PX4 EKF2 calls an
/// instance unhealthy after 20 ms without output).
pub const LOCKSTEP_FAILOVER_NS: u64 = 20_000_000;

/// A sample whose floats can be checked (NaN/Inf).
pub trait Finite {
    /// True when every float is finite.
    fn finite(&self) -> bool;
}

impl Finite for Torque {
    fn finite(&self) -> bool {
        self.is_finite()
    }
}

impl Finite for Estimate {
    fn finite(&self) -> bool {
        self.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::Header;

    const EPOCH: u64 = 7;

    fn torque(replica: Replica, tick: u64, nm: f64) -> Torque {
        Torque {
            header: Header {
                tick,
                epoch: EPOCH,
                flags: replica.flag(),
                publish_ns: 1000 * tick + replica.index() as u64,
                ..Header::default()
            },
            torque_nm: [nm, 0.0, 0.0],
            ..Torque::default()
        }
    }

    /// Runs tick `k` with both replicas answering `nm`, the serving one first.
    fn both(s: &mut Standby<Torque>, k: u64, nm: f64) -> Replica {
        s.begin(EPOCH, k);
        let first = s.serving();
        assert_eq!(s.offer(torque(first, k, nm)), Offered::Candidate);
        assert_eq!(s.offer(torque(first.other(), k, nm)), Offered::Candidate);
        let r = s.choice(false).expect("the serving replica answered");
        s.take(r);
        r
    }

    #[test]
    fn flags_name_the_replica_and_its_process() {
        assert_eq!(Replica::of_flags(0), Replica::A);
        assert_eq!(
            Replica::of_flags(Replica::B.flag() | flags::WARM),
            Replica::B
        );
        assert_eq!(Replica::B.suffix(), "-b");
        assert_eq!("b".parse::<Replica>(), Ok(Replica::B));
        assert!("c".parse::<Replica>().unwrap_err().contains("`a` or `b`"));
    }

    #[test]
    fn the_output_compares_bit_for_bit_without_times_and_replica_flags() {
        let a = torque(Replica::A, 3, 1e-3);
        let mut b = torque(Replica::B, 3, 1e-3);
        b.header.rejected_samples = 4;
        b.compute_ns = 99;
        assert!(
            a.same_output(&b),
            "times, counts and the replica flag do not count"
        );
        b.torque_nm[0] = f64::from_bits(1e-3f64.to_bits() + 1);
        assert!(!a.same_output(&b), "one ulp does");
        let mut c = torque(Replica::B, 3, 1e-3);
        c.header.flags |= flags::DEGRADED;
        assert!(!a.same_output(&c), "a computed flag does");
        let mut z = torque(Replica::B, 3, 0.0);
        z.torque_nm[0] = -0.0;
        assert!(
            !torque(Replica::A, 3, 0.0).same_output(&z),
            "−0 is not +0 bitwise"
        );
    }

    #[test]
    fn the_serving_replica_is_taken_as_soon_as_it_answers() {
        let mut s = Standby::new();
        s.begin(EPOCH, 0);
        assert_eq!(s.choice(false), None, "nothing yet");
        s.offer(torque(Replica::B, 0, 1.0));
        assert_eq!(
            s.choice(false),
            None,
            "the standby alone does not end the wait"
        );
        s.offer(torque(Replica::A, 0, 1.0));
        assert_eq!(s.choice(false), Some(Replica::A));
        assert_eq!(s.take(Replica::A).header.flags, 0);
        assert_eq!(s.served().ticks, [1, 0]);
    }

    #[test]
    fn the_standby_takes_over_only_in_sync_and_once_the_wait_gave_up() {
        let mut s = Standby::new();
        for k in 0..SYNC_TICKS - 1 {
            both(&mut s, k, 1.0);
        }
        // A is silent at tick SYNC_TICKS − 1: B has agreed for one tick too few.
        let k = SYNC_TICKS - 1;
        s.begin(EPOCH, k);
        s.offer(torque(Replica::B, k, 1.0));
        assert!(!s.standby_ready());
        assert_eq!(
            s.choice(true),
            None,
            "not in sync yet: hold, as without a standby"
        );
        // Once in sync, B serves A's missing tick, and from then on.
        let mut s = Standby::new();
        for k in 0..SYNC_TICKS {
            both(&mut s, k, 1.0);
        }
        let k = SYNC_TICKS;
        s.begin(EPOCH, k);
        s.offer(torque(Replica::B, k, 2.0));
        assert!(s.standby_ready());
        assert_eq!(s.choice(false), None, "still waiting for the serving one");
        assert_eq!(s.choice(true), Some(Replica::B));
        assert_eq!(s.take(Replica::B).torque_nm[0], 2.0);
        assert_eq!(s.serving(), Replica::B);
        assert_eq!(s.served().failovers, 1);
    }

    #[test]
    fn a_replica_that_failed_serves_again_only_after_it_is_back_in_sync() {
        let mut s = Standby::new();
        for k in 0..SYNC_TICKS {
            both(&mut s, k, 1.0);
        }
        let mut k = SYNC_TICKS;
        s.begin(EPOCH, k);
        s.offer(torque(Replica::B, k, 1.0));
        s.take(s.choice(true).unwrap());
        assert_eq!(s.serving(), Replica::B);
        // A comes back: B serves on although A answers first (no switch back), and A is not
        // a failover target until it agreed SYNC_TICKS times.
        for _ in 0..SYNC_TICKS - 1 {
            k += 1;
            s.begin(EPOCH, k);
            s.offer(torque(Replica::A, k, 1.0));
            assert_eq!(s.choice(false), None, "A does not serve while B is there");
            s.offer(torque(Replica::B, k, 1.0));
            assert_eq!(s.take(s.choice(false).unwrap()).replica(), Replica::B);
        }
        assert!(!s.in_sync(Replica::A));
        k += 1;
        both(&mut s, k, 1.0);
        assert!(s.in_sync(Replica::A));
        assert_eq!(s.served().failovers, 1);
    }

    #[test]
    fn a_late_copy_is_compared_and_a_missing_or_different_one_breaks_the_sync() {
        let mut s = Standby::new();
        let mut k = 0;
        // A answers, B's copy comes after the tick was decided (during the next wait).
        for _ in 0..SYNC_TICKS {
            s.begin(EPOCH, k);
            if k > 0 {
                assert_eq!(
                    s.offer(torque(Replica::B, k - 1, 1.0)),
                    Offered::LateCopy { same: true }
                );
            }
            s.offer(torque(Replica::A, k, 1.0));
            s.take(Replica::A);
            k += 1;
        }
        s.begin(EPOCH, k);
        s.offer(torque(Replica::B, k - 1, 1.0));
        assert!(s.in_sync(Replica::B));
        // A different copy resets it.
        s.offer(torque(Replica::A, k, 1.0));
        s.take(Replica::A);
        k += 1;
        s.begin(EPOCH, k);
        assert_eq!(
            s.offer(torque(Replica::B, k - 1, 1.5)),
            Offered::LateCopy { same: false }
        );
        assert!(!s.in_sync(Replica::B));
        assert_eq!(s.served().mismatches, 1);
        // So does a copy that never comes, once it is LATE_COPY_TICKS old.
        for _ in 0..LATE_COPY_TICKS {
            both(&mut s, k, 1.0);
            k += 1;
        }
        assert!(s.in_sync(Replica::B));
        s.begin(EPOCH, k);
        s.offer(torque(Replica::A, k, 1.0));
        s.take(Replica::A);
        let missing = k;
        for _ in 0..LATE_COPY_TICKS - 1 {
            k += 1;
            s.begin(EPOCH, k);
            s.offer(torque(Replica::A, k, 1.0));
            s.take(Replica::A);
            assert!(
                s.in_sync(Replica::B),
                "B's copy of tick {missing} may still come"
            );
        }
        k += 1;
        s.begin(EPOCH, k);
        s.offer(torque(Replica::A, k, 1.0));
        s.take(Replica::A);
        assert!(
            !s.in_sync(Replica::B),
            "B's copy of tick {missing} never came"
        );
    }

    #[test]
    fn duplicates_and_stale_samples_are_told_apart() {
        let mut s = Standby::new();
        assert_eq!(s.offer(torque(Replica::A, 0, 1.0)), Offered::Stale);
        s.begin(EPOCH, 4);
        assert_eq!(s.offer(torque(Replica::A, 4, 1.0)), Offered::Candidate);
        assert_eq!(s.offer(torque(Replica::A, 4, 1.0)), Offered::Duplicate);
        assert_eq!(s.offer(torque(Replica::A, 2, 1.0)), Offered::Stale);
        s.take(Replica::A);
        s.begin(EPOCH, 5);
        assert_eq!(s.offer(torque(Replica::A, 4, 1.0)), Offered::Duplicate);
    }

    #[test]
    fn the_other_replicas_copy_of_a_tick_is_dropped_a_duplicate_is_not() {
        let mut c = FirstCopy::default();
        assert!(!c.is_other_copy(&torque(Replica::B, 0, 1.0)));
        c.taken(&torque(Replica::B, 0, 1.0));
        assert!(c.is_other_copy(&torque(Replica::A, 0, 1.0)));
        assert!(
            !c.is_other_copy(&torque(Replica::B, 0, 1.0)),
            "the gate rejects a duplicate"
        );
        assert!(
            !c.is_other_copy(&torque(Replica::A, 1, 1.0)),
            "the next tick is taken"
        );
        assert!(
            !c.is_other_copy(&torque(Replica::A, 0, f64::NAN)),
            "bad: rejected, counted"
        );
    }

    #[test]
    fn one_replica_alone_behaves_as_without_a_standby() {
        let mut s = Standby::new();
        for k in 0..100 {
            s.begin(EPOCH, k);
            if k % 7 == 3 {
                assert_eq!(s.choice(true), None, "a missing tick holds");
                continue;
            }
            s.offer(torque(Replica::A, k, 1.0));
            assert_eq!(s.choice(false), Some(Replica::A));
            s.take(Replica::A);
        }
        assert_eq!(s.served().failovers, 0);
        assert_eq!(s.serving(), Replica::A);
    }

    fn copy(replica: Replica, tick: u64, nm: f64, serving: bool) -> Torque {
        let mut t = torque(replica, tick, nm);
        if serving {
            t.header.flags |= flags::FROM_SERVING;
        }
        t
    }

    fn offered(s: &mut ServedCopy, t: Torque, due_ns: u64) -> Vec<(u64, f64)> {
        let mut out = Vec::new();
        assert!(s.offer(t, due_ns, |t| out.push((t.header.tick, t.torque_nm[0]))));
        out
    }

    #[test]
    fn the_observer_integrates_the_copy_the_plant_applies() {
        let mut s = ServedCopy::default();
        // The serving replica's copy is integrated at once, the other's dropped.
        assert_eq!(
            offered(&mut s, copy(Replica::A, 1, 1.0, true), 10),
            [(1, 1.0)]
        );
        assert!(offered(&mut s, copy(Replica::B, 1, 9.0, false), 10).is_empty());
        // The standby's copy first (other bits: it used an older estimate): held, and
        // dropped once the serving copy comes.
        assert!(offered(&mut s, copy(Replica::B, 2, 9.0, false), 20).is_empty());
        assert_eq!(s.due_ns(), Some(20));
        assert_eq!(
            offered(&mut s, copy(Replica::A, 2, 2.0, true), 20),
            [(2, 2.0)]
        );
        assert_eq!(s.due_ns(), None);
        assert_eq!(s.take_due(100), None);
        // A replica's own tick again (an injected duplicate) is refused, for the count.
        assert!(!s.offer(copy(Replica::A, 2, 2.0, true), 30, |_| panic!("integrated")));
        assert!(!s.offer(copy(Replica::B, 1, 9.0, false), 30, |_| panic!(
            "integrated"
        )));
    }

    #[test]
    fn without_the_serving_copy_the_standbys_is_integrated_when_the_plant_takes_it() {
        let mut s = ServedCopy::default();
        assert!(offered(&mut s, copy(Replica::B, 5, 5.0, false), 30).is_empty());
        assert_eq!(s.take_due(29), None, "not before the plant's failover");
        assert_eq!(s.take_due(30).map(|t| t.header.tick), Some(5));
        // A late serving copy of that tick changes nothing.
        assert!(offered(&mut s, copy(Replica::A, 5, 7.0, true), 40).is_empty());
        // Held, then the next tick's copy comes first: the held one is integrated first.
        assert!(offered(&mut s, copy(Replica::B, 6, 6.0, false), 50).is_empty());
        assert_eq!(
            offered(&mut s, copy(Replica::B, 7, 7.0, true), 60),
            [(6, 6.0), (7, 7.0)]
        );
    }
}
