//! The loop's tick order, written once (docs/design.md, Processes): per tick k the plant's
//! `State(k)`, the answer to it — the controller's `Torque(k)` and the observer's
//! `Estimate(k+1)` — then the plant integrates [t_k, t_k + h] under the torque applied; the
//! run's last tick is answered but not integrated past.
//!
//! [`step_tick`] is that order with the answer left open: in process, [`Loop`] answers with the
//! controller and the observer (the reference run, `adrc_sim::run_loop`, and the benchmark's
//! floor); across processes, the answer is the exchange with a remote controller, decided by
//! the plant's own [`TickProtocol`](adrc_plant::protocol::TickProtocol) (the benchmark's
//! two-process loop). [`Loop::tick_with`] hands each part's sample to a hook as soon as it is
//! computed (a sink, or a clock timing the parts); [`Loop::tick`] is the same tick without one,
//! and costs nothing more than the four calls.
//!
//! The module uses only the plant, controller, observer and common crates, so that a crate
//! without this one as a dependency can compile the same source.

use std::convert::Infallible;

use adrc_common::config::{Config, ConfigError, Law};
use adrc_common::sample::{Estimate, State, Torque};
use adrc_controller::Controller;
use adrc_observer::Observer;
use adrc_plant::actuation::Actuation;
use adrc_plant::Plant;

/// One tick in the loop's order: the plant's `State(k)`, then `answer(&State(k), last)`, where
/// `last` says whether k is the run's last tick (`last_tick`); the answer returns what the
/// tick produced and the [`Actuation`] to integrate with. Unless k is the last tick, the plant
/// then integrates [t_k, t_k + h] under it ([`Plant::step_with_flags`]; in process, a fresh
/// torque with no flags is exactly [`Plant::step`]).
///
/// # Errors
/// The answer's error, which ends the tick before the plant integrates.
#[inline(always)]
pub fn step_tick<T, E>(
    plant: &mut Plant,
    last_tick: u64,
    answer: impl FnOnce(&State, bool) -> Result<(T, Actuation), E>,
) -> Result<T, E> {
    let state = plant.state();
    let last = state.header.tick == last_tick;
    let (out, act) = answer(&state, last)?;
    if !last {
        plant.step_with_flags(&act.torque_nm, act.flags);
    }
    Ok(out)
}

/// The part of an in-process tick that has just ended, with its sample, as [`Loop::tick_with`]
/// reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Part<'a> {
    /// The plant's `State(k)` is read.
    State(&'a State),
    /// The controller computed `Torque(k)`.
    Torque(&'a Torque),
    /// The observer computed `Estimate(k+1)` (not on the last tick).
    Estimate(&'a Estimate),
    /// The plant integrated [t_k, t_k + h] (not on the last tick).
    Step,
}

impl Part<'_> {
    /// 0, 1, 2, 3 for [`Part::State`], [`Part::Torque`], [`Part::Estimate`], [`Part::Step`]:
    /// the order of the parts in a tick.
    #[must_use]
    pub fn index(&self) -> usize {
        match self {
            Part::State(_) => 0,
            Part::Torque(_) => 1,
            Part::Estimate(_) => 2,
            Part::Step => 3,
        }
    }
}

/// The in-process loop: plant, controller and observer of one run, and the estimate the next
/// tick's controller uses.
#[derive(Debug, Clone)]
pub struct Loop {
    plant: Plant,
    controller: Controller,
    observer: Observer,
    estimate: Option<Estimate>,
    last_tick: u64,
}

impl Loop {
    /// The run `config` describes with `law`, at tick 0.
    ///
    /// # Errors
    /// An invalid `config`.
    pub fn new(config: &Config, law: Law) -> Result<Loop, ConfigError> {
        Ok(Loop {
            plant: Plant::new(config)?,
            controller: Controller::new(config, law)?,
            observer: Observer::new(config)?,
            estimate: None,
            last_tick: config.scenario.horizon_ticks(),
        })
    }

    /// The run's last tick (answered, not integrated past).
    #[must_use]
    pub fn last_tick(&self) -> u64 {
        self.last_tick
    }

    /// The plant, at the tick the loop runs next.
    #[must_use]
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Runs the current tick k ([`step_tick`]): `State(k)`; the controller's `Torque(k)` from it
    /// and `Estimate(k)` (none at tick 0); unless k is the last tick, the observer's
    /// `Estimate(k+1)` from `Torque(k)` and the plant's integration under `Torque(k)`.
    /// Returns whether k was the last tick: the run is over (a further call would answer the
    /// last State again).
    #[inline]
    pub fn tick(&mut self) -> bool {
        match self.tick_with(|_| Ok::<(), Infallible>(())) {
            Ok(last) => last,
            Err(never) => match never {},
        }
    }

    /// [`Loop::tick`], calling `on` right after each part of the tick with its sample
    /// ([`Part`]), in order; on the last tick only with [`Part::State`] and [`Part::Torque`].
    ///
    /// # Errors
    /// The first error of `on`, which ends the tick at once: before the integration, unless
    /// it is the error of [`Part::Step`].
    #[inline]
    pub fn tick_with<E>(
        &mut self,
        mut on: impl FnMut(Part<'_>) -> Result<(), E>,
    ) -> Result<bool, E> {
        let Loop {
            plant,
            controller,
            observer,
            estimate,
            last_tick,
        } = self;
        let last = step_tick(plant, *last_tick, |state, last| {
            on(Part::State(state))?;
            let torque = controller.on_state(state, estimate.as_ref());
            on(Part::Torque(&torque))?;
            if !last {
                let next = estimate.insert(observer.on_torque(&torque));
                on(Part::Estimate(next))?;
            }
            let act = Actuation {
                torque_nm: torque.torque(),
                flags: 0,
            };
            Ok((last, act))
        })?;
        if !last {
            on(Part::Step)?;
        }
        Ok(last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc_common::flags;
    use adrc_plant::protocol::{TickProtocol, TickTiming};

    fn short(ticks: u64) -> Config {
        let mut c = Config::default();
        c.scenario.horizon_s = ticks as f64 * c.scenario.period_s;
        c
    }

    /// The parts `tick_with` reported, by index, and the ticks of their samples.
    fn parts(lp: &mut Loop) -> (bool, Vec<(usize, Option<u64>)>) {
        let mut seen = Vec::new();
        let last = lp
            .tick_with(|p| {
                let tick = match p {
                    Part::State(s) => Some(s.header.tick),
                    Part::Torque(t) => Some(t.header.tick),
                    Part::Estimate(e) => Some(e.header.tick),
                    Part::Step => None,
                };
                seen.push((p.index(), tick));
                Ok::<(), Infallible>(())
            })
            .unwrap();
        (last, seen)
    }

    #[test]
    fn reports_every_part_in_order_and_stops_at_the_last_tick() {
        let mut lp = Loop::new(&short(3), Law::Adrc).unwrap();
        assert_eq!(lp.last_tick(), 3);
        for k in 0..3 {
            let (last, seen) = parts(&mut lp);
            assert!(!last);
            assert_eq!(
                seen,
                [(0, Some(k)), (1, Some(k)), (2, Some(k + 1)), (3, None)]
            );
            assert_eq!(lp.plant().tick(), k + 1);
        }
        let (last, seen) = parts(&mut lp);
        assert!(last);
        assert_eq!(seen, [(0, Some(3)), (1, Some(3))]);
        // The last tick is not integrated past.
        assert_eq!(lp.plant().tick(), 3);
    }

    #[test]
    fn an_error_of_the_hook_ends_the_tick_before_the_plant_integrates() {
        let mut lp = Loop::new(&short(3), Law::Adrc).unwrap();
        let r = lp.tick_with(|p| {
            if p.index() == 2 {
                Err(p.index())
            } else {
                Ok(())
            }
        });
        assert_eq!(r, Err(2));
        assert_eq!(lp.plant().tick(), 0);
        let mut plant = Plant::new(&short(5)).unwrap();
        let r: Result<(), &str> = step_tick(&mut plant, 5, |_, _| Err("gone"));
        assert_eq!(r, Err("gone"));
        assert_eq!(plant.tick(), 0);
    }

    #[test]
    fn the_plant_side_under_its_protocol_follows_the_in_process_trajectory() {
        // The two-process loop's plant side (the plant's TickProtocol deciding what State(k)
        // carries and what is applied) with every torque answered in time integrates exactly
        // what the in-process loop does.
        let config = short(200);
        let mut reference = Vec::new();
        let mut lp = Loop::new(&config, Law::Adrc).unwrap();
        let mut state = State::default();
        while !lp
            .tick_with(|p| {
                match p {
                    Part::State(s) => state = *s,
                    Part::Torque(t) => reference.push((state, *t)),
                    Part::Estimate(_) | Part::Step => {}
                }
                Ok::<(), Infallible>(())
            })
            .unwrap()
        {}
        assert_eq!(reference.len(), 201);

        let mut plant = Plant::new(&config).unwrap();
        let mut protocol = TickProtocol::new(42, &config);
        let mut controller = Controller::new(&config, Law::Adrc).unwrap();
        let mut observer = Observer::new(&config).unwrap();
        let mut estimate = None;
        for (k, (s, t)) in reference.iter().enumerate() {
            let last = step_tick(&mut plant, protocol.last_tick(), |state, last| {
                let state = protocol.stamp(*state, TickTiming::default());
                assert_eq!(state.header.epoch, 42);
                assert_eq!(state.header.flags & flags::END_OF_RUN != 0, last);
                assert_eq!(
                    (state.q, state.omega_rad_s, state.applied_torque_nm),
                    (s.q, s.omega_rad_s, s.applied_torque_nm),
                    "tick {k}"
                );
                let torque = controller.on_state(&state, estimate.as_ref());
                assert_eq!(torque.torque_nm, t.torque_nm, "tick {k}");
                if !last {
                    estimate = Some(observer.on_torque(&torque));
                }
                let fresh = protocol.admit(torque, 0);
                assert!(fresh.is_some());
                let act = protocol.after_wait(fresh, 0, 1);
                assert_eq!(act.flags, 0);
                Ok::<_, Infallible>((last, act))
            })
            .unwrap();
            assert_eq!(last, k == 200);
        }
        assert_eq!(plant.tick(), 200);
        assert_eq!(protocol.rejected(), 0);
    }
}
