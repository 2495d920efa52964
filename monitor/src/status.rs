//! What the monitor prints: the live status line ([`status_line`], on stderr every status
//! interval) and the end-of-run report ([`report`], on stdout; `adrc-log` prints it too).

use adrc_ipc::service::Liveness;

use crate::faults::{Faults, Process, ReplicaId, RoleFaults};
use crate::recorder::Recorder;
use crate::summary::{LatencyNs, ServedBy, Summary};

/// µs with one decimal, e.g. `12.3us`.
fn us(ns: u64) -> String {
    format!("{:.1}us", ns as f64 / 1e3)
}

/// µs with one decimal from a fractional ns value (a mean).
fn us_f(ns: f64) -> String {
    format!("{:.1}us", ns / 1e3)
}

fn percentiles(l: Option<LatencyNs>) -> String {
    l.map_or("-".to_string(), |l| {
        format!(
            "min {} mean {} p50 {} p99 {} p99.9 {} p99.99 {} max {}",
            us(l.min),
            us_f(l.mean),
            us(l.p50),
            us(l.p99),
            us(l.p999),
            us(l.p9999),
            us(l.max)
        )
    })
}

/// The monitor's one-line live status, e.g. `t=3.0s tick=3000 rate=1000/s loop min=9.1us
/// mean=12.9us p50=12.3us p99=40.1us max=210.0us late min=0.3us mean=2.1us max=57.0us misses=0
/// violations=0 rejected=0 lost=0 noise: steal 0, ivcs 21.3k, noisy 2/60 alive: plant
/// controller observer` (min / mean / max as cyclictest prints them, beside the percentiles;
/// `late`: how late the plant woke for its ticks); `noise` is the noise record's part
/// ([`crate::noise::analysis::status_part`]; left out when empty), `alive` lists the live
/// processes. With a standby `serving: controller b, observer a` (who served the last row)
/// comes before `alive`. While processes (or replicas) are lost it ends with e.g.
/// `LOST: controller since tick 3000`.
#[must_use]
pub fn status_line(rec: &Recorder, rows_per_s: f64, alive: &str, noise: &str) -> String {
    let s = rec.summary();
    let tick = rec
        .last_written()
        .map_or("-".to_string(), |(_, k)| k.to_string());
    let lat = s.latency_ns.map_or("loop -".to_string(), |l| {
        format!(
            "loop min={} mean={} p50={} p99={} max={}",
            us(l.min),
            us_f(l.mean),
            us(l.p50),
            us(l.p99),
            us(l.max)
        )
    });
    let late = s
        .timing_ns
        .and_then(|t| t.tick_lateness)
        .map_or(String::new(), |l| {
            format!(
                " late min={} mean={} max={}",
                us(l.min),
                us_f(l.mean),
                us(l.max)
            )
        });
    let applied = s.applied_torque_violations.unwrap_or(0);
    let applied = if applied > 0 {
        format!(" applied-violations={applied}")
    } else {
        String::new()
    };
    let t = rec.last_t_s();
    let t = if t.is_finite() {
        format!("{t:.1}s")
    } else {
        "-".to_string()
    };
    let faults = rec.faults();
    let lost: Vec<String> = faults
        .lost()
        .iter()
        .map(|(role, k)| format!("{role} since tick {k}"))
        .chain(
            faults
                .lost_replicas()
                .iter()
                .map(|(r, k)| format!("{r} since tick {k}")),
        )
        .collect();
    let lost = if lost.is_empty() {
        String::new()
    } else {
        format!(" LOST: {}", lost.join(", "))
    };
    let noise = if noise.is_empty() {
        String::new()
    } else {
        format!(" {noise}")
    };
    let serving = if rec.has_standby() {
        let (c, o) = rec.serving();
        let letter = |r: Option<adrc_common::replica::Replica>| r.map_or("-", |r| r.letter());
        format!(" serving: controller {}, observer {}", letter(c), letter(o))
    } else {
        String::new()
    };
    format!(
        "t={t} tick={tick} rate={rows_per_s:.0}/s {lat}{late} misses={} violations={}{applied} \
         rejected={} lost={}{noise}{serving} alive: {alive}{lost}",
        s.deadline_misses,
        s.torque_bound_violations,
        s.rejected_samples,
        s.lost_ticks.unwrap_or(0),
    )
}

/// The end-of-run report's lines on faults: one per process (and, with a standby, replica)
/// that was lost, e.g. `  controller lost 1x: ticks 3000-3412 (silent)`; empty when none was.
fn fault_lines(faults: &Faults) -> String {
    let roles = Process::ALL.map(|r| (r.name(), faults.role(r)));
    let replicas: Vec<(&str, &RoleFaults)> = faults
        .replicas
        .as_ref()
        .map(|rf| ReplicaId::ALL.map(|r| (r.name(), rf.replica(r))).to_vec())
        .unwrap_or_default();
    let mut out = String::new();
    for (name, f) in roles.into_iter().chain(replicas) {
        if f.episodes.is_empty() {
            continue;
        }
        let episodes: Vec<String> = f
            .episodes
            .iter()
            .map(|e| {
                let end = e
                    .recovered_tick
                    .map_or("not recovered".to_string(), |k| k.to_string());
                format!("ticks {}-{end} ({})", e.lost_tick, e.how.name())
            })
            .collect();
        out += &format!(
            "  {:<15} lost {}x, recovered {}x, restarted {}x: {}\n",
            name,
            f.episodes.len(),
            f.recoveries,
            f.restarts,
            episodes.join(", ")
        );
    }
    out
}

/// The end-of-run report printed to stdout, one item a line.
#[must_use]
pub fn report(s: &Summary) -> String {
    let opt = |v: Option<u64>| v.unwrap_or(0);
    let (w, m, l) = (s.ise_omega_e, s.max_abs_torque_nm, s.torque_limit_nm);
    let mut out = format!(
        "law {}: {} ticks recorded ({} mode)\n",
        s.law,
        s.ticks,
        s.mode.as_deref().unwrap_or("?")
    );
    out += &format!("  ISE beta        {:.6e} rad^2 s\n", s.ise_beta);
    out += &format!(
        "  ISE omega_e     {:.6e} {:.6e} {:.6e} rad^2/s\n",
        w[0], w[1], w[2]
    );
    if let Some(q) = s.qv_norm_at_0_5s {
        out += &format!("  |qe_v|(0.5 s)   {q:.4e}\n");
    }
    out += &format!("  |qe_v| final    {:.4e}\n", s.qv_norm_final);
    out += &format!(
        "  max |torque|    {:.4e} {:.4e} {:.4e} N m (limit {:.1e} {:.1e} {:.1e})\n",
        m[0], m[1], m[2], l[0], l[1], l[2]
    );
    out += &format!(
        "  torque bound violations {} (applied: {})\n",
        s.torque_bound_violations,
        opt(s.applied_torque_violations)
    );
    out += &format!("  loop latency    {}\n", percentiles(s.latency_ns));
    if let Some(l) = s.timing_ns.and_then(|t| t.tick_lateness) {
        out += &format!("  tick lateness   {}\n", percentiles(Some(l)));
    }
    if let Some(e) = s.end_to_end_ns {
        // Due time → Torque at the plant, every tick: what the vehicle feels.
        out += &format!(
            "  end to end      {} ({} ticks, {:.3} % missed)\n",
            percentiles(Some(e.latency)),
            e.ticks + e.backfilled,
            100.0 * e.miss_rate
        );
    }
    out += &format!(
        "  deadline misses {}, failsafe ticks {}, degraded ticks {}, without torque {}, \
         lost {}, rejected {}, plant restarts {}, schedule slips {}\n",
        s.deadline_misses,
        s.failsafe_ticks,
        s.degraded_ticks,
        opt(s.ticks_without_torque),
        opt(s.lost_ticks),
        s.rejected_samples,
        opt(s.plant_restarts),
        opt(s.schedule_slips)
    );
    if let Some(r) = s.tick_rate_hz {
        out += &format!("  tick rate       {r:.0} /s\n");
    }
    if let Some(n) = &s.noise {
        out += &crate::noise::analysis::report_lines(n);
    }
    if let Some(sb) = &s.standby {
        let part = |name: &str, b: &ServedBy| {
            format!(
                "{name} a {} ticks, b {}, {} failover(s), {} at the end",
                b.ticks_a,
                b.ticks_b,
                b.failovers,
                b.serving.map_or("none", |r| r.letter())
            )
        };
        out += &format!(
            "  standby         {}; {}\n",
            part("controller", &sb.controller),
            part("observer", &sb.observer)
        );
    }
    if let Some(f) = &s.faults {
        out += &fault_lines(f);
    }
    out
}

/// The processes alive at the last liveness reading, for the status line ("none", or the
/// reading's error).
#[must_use]
pub fn alive_names(alive: &Result<Liveness, String>) -> String {
    match alive {
        Ok(l) => {
            let up = [
                ("plant", l.plant),
                ("controller", l.controller),
                ("controller-b", l.standby[0]),
                ("observer", l.observer),
                ("observer-b", l.standby[1]),
            ];
            let names: Vec<&str> = up.iter().filter(|u| u.1).map(|u| u.0).collect();
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(" ")
            }
        }
        Err(e) => format!("? ({e})"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorder::tests::{state, torque, EPOCH};
    use adrc_common::config::Config;
    use adrc_common::flags;

    #[test]
    fn a_controller_gap_is_in_the_faults_the_status_and_the_report() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let gap = 10..15;
        for k in 0..30 {
            let mut s = state(EPOCH, k);
            if k > 0 && gap.contains(&(k - 1)) {
                s.header.flags = flags::DEADLINE_MISSED | flags::TORQUE_HELD;
            }
            r.on_state(s);
            if !gap.contains(&k) {
                r.on_torque(torque(EPOCH, k));
            }
            r.poll();
            if k == 16 {
                let line = status_line(&r, 1000.0, "plant", "");
                assert!(
                    line.ends_with("alive: plant LOST: controller since tick 10"),
                    "{line}"
                );
            }
        }
        let events: Vec<String> = r
            .take_fault_events()
            .iter()
            .map(|e| e.to_string())
            .collect();
        assert_eq!(
            events,
            vec![
                "controller lost at tick 10 (t=0.010s, silent)",
                "controller recovered at tick 15 (t=0.015s) after 5 ticks",
            ]
        );
        assert!(status_line(&r, 1000.0, "plant", "").ends_with("alive: plant"));
        r.finish();
        let s = r.summary();
        let f = s.faults.as_ref().unwrap();
        assert_eq!(f.controller.episodes.len(), 1);
        let e = f.controller.episodes[0];
        assert_eq!((e.lost_tick, e.recovered_tick), (10, Some(15)));
        assert_eq!((f.controller.recoveries, f.controller.restarts), (1, 0));
        assert_eq!((f.deadline_misses, f.ticks_without_torque), (5, 5));
        assert_eq!(s.deadline_misses, 5);
        assert!(
            report(&s).contains(
                "  controller      lost 1x, recovered 1x, restarted 0x: ticks 10-15 (silent)\n"
            ),
            "{}",
            report(&s)
        );
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["faults"]["controller"]["episodes"][0]["how"], "silent");
        assert_eq!(v["faults"]["plant"]["restarts"], 0);
    }

    #[test]
    fn status_and_report_name_the_counts() {
        let c = Config::default();
        let mut r = Recorder::new(&c);
        let line = status_line(&r, 0.0, "none", "");
        assert!(
            line.starts_with("t=- tick=- rate=0/s loop - misses=0"),
            "{line}"
        );
        for k in 0..3 {
            r.on_state(state(EPOCH, k));
            r.on_torque(torque(EPOCH, k));
        }
        r.poll();
        let line = status_line(&r, 1000.0, "plant controller", "");
        assert!(
            line.starts_with(
                "t=0.0s tick=1 rate=1000/s loop min=10.0us mean=10.0us p50=10.0us p99=10.0us \
                 max=10.0us late min=0.5us mean=0.5us max=0.5us misses=0"
            ),
            "{line}"
        );
        assert!(
            line.ends_with("misses=0 violations=0 rejected=0 lost=0 alive: plant controller"),
            "{line}"
        );
        r.finish();
        let text = report(&r.summary());
        assert!(
            text.starts_with("law quaternion-pd: 3 ticks recorded (realtime mode)\n"),
            "{text}"
        );
        assert!(
            text.contains(
                "  loop latency    min 10.0us mean 10.0us p50 10.0us p99 10.0us p99.9 10.0us \
                 p99.99 10.0us max 10.0us\n  tick lateness   min 0.5us"
            ),
            "{text}"
        );
        assert!(text.contains("tick rate       1000 /s"), "{text}");
        assert!(!text.contains(" lost 1x"), "{text}");
    }

    #[test]
    fn the_noise_record_is_in_the_status_line_and_the_report() {
        use crate::noise::analysis::{NoiseSummary, SlowTicks};
        let c = Config::default();
        let mut r = Recorder::new(&c);
        r.on_state(state(EPOCH, 0));
        r.poll();
        let line = status_line(&r, 1000.0, "plant", "noise: steal 0, ivcs 12, noisy 0/20");
        assert!(
            line.ends_with("lost=0 noise: steal 0, ivcs 12, noisy 0/20 alive: plant"),
            "{line}"
        );
        r.finish();
        let mut s = r.summary();
        assert!(!report(&s).contains("noise"));
        let json = r#"{"sample_period_ns": 50000000, "samples": 3, "span_ns": 100000000,
            "cpus": [{"cpu": 0, "steal_ns": 10000000, "interrupts": 250, "loop_cpu": true},
                     {"cpu": 1, "steal_ns": null, "interrupts": 90, "loop_cpu": false}],
            "roles": {"plant": {"pids": [7], "cpus": [0], "involuntary_ctx_switches": 3,
                                "runqueue_wait_ns": 1500000, "foreign_wait_ns": 500000},
                      "controller": {"pids": [], "cpus": [], "involuntary_ctx_switches": null,
                                     "runqueue_wait_ns": null},
                      "observer": {"pids": [8, 9], "cpus": [0, 1],
                                   "involuntary_ctx_switches": 0, "runqueue_wait_ns": 0},
                      "monitor": {"pids": [6], "cpus": [1], "involuntary_ctx_switches": 1,
                                  "runqueue_wait_ns": 20000}},
            "intervals": {"total": 2, "noisy": 1, "noisy_share": 0.5, "steal": 1,
                          "interrupts": 0, "involuntary_ctx_switches": 0, "foreign_wait": 0}}"#;
        let mut n: NoiseSummary = serde_json::from_str(json).unwrap();
        n.slow_ticks = Some(SlowTicks {
            threshold_ns: 200_000,
            ticks: 100,
            total: 4,
            in_noisy_intervals: 3,
            in_quiet_intervals: 1,
            outside_record: 0,
        });
        s.noise = Some(n);
        let text = report(&s);
        for want in [
            "  noise           cpu0 (loop) steal 10.0 ms, 250 interrupts; cpu1 steal ?, 90 \
             interrupts\n",
            "    plant         pid 7 on cpu 0: 3 involuntary switches, run-queue wait 1.5 ms (0.5 \
             ms behind others)\n",
            "    controller    pid ? on cpu ?: ? involuntary switches, run-queue wait ? (? behind \
             others)\n",
            "    observer      pid 8,9 on cpu 0,1: 0 involuntary switches",
            "    intervals     2 of 50 ms, 1 noisy (50.0 % of the time): steal 1, interrupts 0, \
             involuntary switches 0, waits behind others 0\n",
            "  slow ticks      4 of 100 above 200.0us or missed: 3 in noisy intervals, 1 in quiet \
             ones, 0 outside the record\n",
        ] {
            assert!(text.contains(want), "{want:?} not in\n{text}");
        }
    }

    #[test]
    fn with_a_standby_the_status_says_who_serves_and_the_report_who_served() {
        use adrc_common::replica::Replica;
        let c = Config::default();
        let mut r = Recorder::new(&c);
        for k in 0..60 {
            let mut s = state(EPOCH, k);
            if k > 20 {
                s.header.flags |= flags::SERVED_BY_B;
            }
            r.on_state(s);
            let mut a = torque(EPOCH, k);
            if k >= 20 {
                a.torque_nm[0] = f64::NAN;
            }
            let mut b = torque(EPOCH, k);
            b.header.flags |= Replica::B.flag();
            r.on_torque(a);
            r.on_torque(b);
            r.poll();
        }
        let line = status_line(&r, 1000.0, "plant", "");
        assert!(
            line.ends_with(
                "serving: controller b, observer a alive: plant LOST: controller-a since tick 20"
            ),
            "{line}"
        );
        r.finish();
        let text = report(&r.summary());
        for want in [
            "  standby         controller a 20 ticks, b 39, 1 failover(s), b at the end; \
             observer a 59 ticks, b 0, 0 failover(s), a at the end\n",
            "  controller-a    lost 1x, recovered 0x, restarted 0x: ticks 20-not recovered \
             (corrupt)\n",
        ] {
            assert!(text.contains(want), "{want:?} not in\n{text}");
        }
        assert!(!text.contains("  controller      lost"), "{text}");
        // Without a standby: neither.
        let mut r = Recorder::new(&c);
        r.on_state(state(EPOCH, 0));
        r.poll();
        assert!(!status_line(&r, 1000.0, "plant", "").contains("serving"));
        assert!(!report(&r.summary()).contains("standby"));
    }

    #[test]
    fn the_alive_list_names_the_loop_processes_up() {
        let l = Liveness {
            plant: true,
            controller: false,
            observer: true,
            monitor: true,
            ..Liveness::default()
        };
        assert_eq!(alive_names(&Ok(l)), "plant observer");
        let standby = Liveness {
            standby: [true, false],
            ..l
        };
        assert_eq!(alive_names(&Ok(standby)), "plant controller-b observer");
        let none = Liveness {
            plant: false,
            controller: false,
            observer: false,
            monitor: true,
            ..Liveness::default()
        };
        assert_eq!(alive_names(&Ok(none)), "none");
        assert_eq!(alive_names(&Err("denied".into())), "? (denied)");
    }
}
