//! The execution of a benchmark plan ([`crate::plan`]), one configuration after another with
//! a progress line each, repeats interleaved with the loop-shaped floor.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use adrc_common::config::Mode;
use anyhow::{Context, Result};
use serde_json::Value;

use crate::child::{interrupted, Interrupted};
use crate::procset::{run_pair, run_set, Bins, LoopKind, Measured, PairSpec};
use crate::repeats::{aggregate, floor_ratios, interleaved, Turn};
use crate::report::{group, Entry};

use crate::plan::*;

/// Settings of a run.
#[derive(Debug, Clone)]
pub struct RunSettings {
    /// Output directory.
    pub out: PathBuf,
    /// Binaries.
    pub bins: Bins,
    /// Prefix base: run i uses `<base>-<i>`.
    pub prefix_base: String,
    /// Keep ticks.csv / timing.csv of each run.
    pub keep_csv: bool,
    /// CPUs we may use.
    pub ids: Vec<usize>,
    /// How often a disturbed configuration is repeated.
    pub retries: u32,
    /// The configuration of the long "best" runs, instead of the sweep's best.
    pub best: Option<(Waits, Pinning)>,
}

/// Parses `--best WAIT[/WAIT/WAIT]:PINNING`, e.g. `yield:monitor-apart`, `spin/spin/block:split`.
pub fn parse_best(text: &str, ncpus: usize) -> Result<(Waits, Pinning)> {
    let (w, p) = text
        .split_once(':')
        .ok_or_else(|| anyhow::anyhow!("--best {text:?}: expected WAIT:PINNING"))?;
    let parse_wait = |s: &str| {
        ALL_WAITS
            .into_iter()
            .find(|w| wait_name(*w) == s)
            .ok_or_else(|| anyhow::anyhow!("--best: unknown wait strategy {s:?}"))
    };
    let parts: Vec<&str> = w.split('/').collect();
    let waits = match parts.as_slice() {
        [one] => [parse_wait(one)?; 3],
        [a, b, c] => [parse_wait(a)?, parse_wait(b)?, parse_wait(c)?],
        _ => {
            anyhow::bail!("--best {text:?}: one wait strategy or three (plant/controller/observer)")
        }
    };
    let pinning = Pinning::available(ncpus)
        .into_iter()
        .find(|x| x.name() == p)
        .ok_or_else(|| anyhow::anyhow!("--best: pinning {p:?} is not available on {ncpus} CPUs"))?;
    Ok((waits, pinning))
}

/// Everything a finished run produced.
#[derive(Debug, Default)]
pub struct Outcome {
    /// One per configuration measured.
    pub entries: Vec<Entry>,
    /// Configurations that failed, with the error.
    pub failures: Vec<(String, String)>,
    /// Combinations left out and why.
    pub skipped: Vec<String>,
}

/// Fills the measured fields of `e` (whose labels are set) from `m`.
fn measured(m: &Measured, mut e: Entry) -> Entry {
    // One window for every process (see `procset::CpuWindow`): from the plant's start to the
    // loop's end. Over each process's own window the shares would not add up: controller and
    // observer poll on after the plant's end until they are stopped. A process whose /proc
    // could not be read falls back to its own window (from wait4), and is named.
    let window = m.cpu_window.clone().unwrap_or_default();
    let span_s = if window.seconds > 0.0 {
        window.seconds
    } else {
        m.exits
            .values()
            .map(|x| x.wall.as_secs_f64())
            .fold(0.0, f64::max)
            .max(1e-9)
    };
    let mut unknown = Vec::new();
    let mut cpu = BTreeMap::new();
    let mut cs = BTreeMap::new();
    for (k, x) in &m.exits {
        let (c, n) = match (
            window.cpu_s.get(k).copied().flatten(),
            window.context_switches.get(k).copied().flatten(),
        ) {
            (Some(c), Some(n)) => (c, n),
            _ => {
                unknown.push(k.clone());
                (x.cpu.as_secs_f64(), x.context_switches)
            }
        };
        cpu.insert(k.clone(), 100.0 * c / span_s);
        cs.insert(k.clone(), n);
    }
    let total: f64 = cpu.values().sum();
    cpu.insert("total".into(), total);
    let total: u64 = cs.values().sum();
    cs.insert("total".into(), total);
    e.hgrm = Some(format!("{}.hgrm", e.name));
    e.processes = m.exits.keys().cloned().collect();
    e.duration_s = m.duration_s;
    e.ticks = m.ticks;
    e.latency_ns = m.latency_ns;
    e.tick_rate_hz = m.tick_rate_hz;
    e.deadline_misses = m.deadline_misses;
    e.cpu_percent = cpu;
    e.context_switches = cs;
    e.extra = m.extra.clone();
    e.extra.insert(
        "cpu_window".into(),
        serde_json::json!({
            "from": "plant start",
            "to": "plant exit (the loop's end)",
            "seconds": (span_s * 1e4).round() / 1e4,
            "unknown": unknown,
        }),
    );
    let round = |v: f64| (v * 10.0).round() / 10.0;
    match &m.steal_percent {
        Some(s) => {
            let per_cpu: BTreeMap<&String, f64> = s.iter().map(|(k, v)| (k, round(*v))).collect();
            e.extra
                .insert("steal_percent".into(), serde_json::json!(per_cpu));
        }
        None => {
            e.extra.insert("steal_percent".into(), Value::Null);
        }
    }
    if is_disturbed(m) {
        let why = format!(
            "disturbed: other work used {:.0}% of a CPU ({:.0}% steal), {:.0}% at peak",
            m.foreign_cpu_percent + m.steal_total_percent(),
            m.steal_total_percent(),
            m.foreign_cpu_peak_percent
        );
        e.note = Some(match e.note.take() {
            Some(n) => format!("{n}; {why}"),
            None => why,
        });
    }
    e
}

/// The best realtime sweep configuration at `rate_hz` other than the default: undisturbed
/// rows first (a disturbed one only if nothing else), then fewest deadline misses, lowest
/// p99.9, lowest p99 (the medians over its repeats). Pathological rows are never the best.
fn best_other<'a>(
    sweep: &'a [(Entry, SetSpec)],
    rate_hz: f64,
    default: &(Waits, String, [Option<usize>; 4]),
) -> Option<&'a (Entry, SetSpec)> {
    let has = |e: &Entry, what: &str| e.note.as_deref().is_some_and(|n| n.contains(what));
    sweep
        .iter()
        .filter(|(e, s)| {
            e.rate_hz == Some(rate_hz)
                && !has(e, "pathological")
                && e.latency_ns.is_some()
                && !(s.waits == default.0 && s.cores == default.2)
        })
        .min_by_key(|(e, _)| {
            let l = e.latency_ns.expect("filtered");
            (has(e, "disturbed"), e.deadline_misses, l.p999, l.p99)
        })
}

/// Runs `jobs` in order, printing a progress line per configuration and one per row.
pub fn run(settings: &RunSettings, jobs: &[Job], skipped: Vec<String>) -> Result<Outcome> {
    let mut out = Outcome {
        skipped,
        ..Outcome::default()
    };
    let mut sweep: Vec<(Entry, SetSpec)> = Vec::new();
    let total = jobs.len();
    let width = total.to_string().len();
    let default = default_spec(&settings.ids);
    for (i, job) in jobs.iter().enumerate() {
        if interrupted() {
            return Err(Interrupted.into());
        }
        let head = format!("[{:>width$}/{total}]", i + 1);
        let ctx = JobCtx {
            settings,
            index: i,
            head: &head,
        };
        let result: Result<Vec<Entry>> = (|| match job {
            Job::Floor { ticks } => {
                println!("{head} in-process floor {ticks} ticks");
                Ok(vec![floor_entry(*ticks, &settings.out)?])
            }
            Job::Set {
                group,
                spec,
                note,
                repeats,
            } => {
                println!(
                    "{head} {}, {repeats} pairs with its floor",
                    describe_set(spec)
                );
                let rows = ctx.set_with_floor(group, spec, note.clone(), "", *repeats)?;
                if *group == group::SWEEP_1K || *group == group::SWEEP_HI {
                    if let Some(real) = rows.iter().find(|e| e.kind == LoopKind::Adrc.name()) {
                        sweep.push((real.clone(), spec.clone()));
                    }
                }
                Ok(rows)
            }
            Job::Long {
                rate_hz,
                seconds,
                pick,
                repeats,
            } => {
                let (spec, why) = match pick {
                    Pick::Default => (
                        SetSpec {
                            mode: Mode::Realtime,
                            rate_hz: *rate_hz,
                            horizon_s: *seconds,
                            waits: default.0,
                            pinning: default.1.clone(),
                            cores: default.2,
                        },
                        "the shipped default",
                    ),
                    Pick::BestOther => match settings
                        .best
                        .as_ref()
                        .map(|(w, p)| (w, p, p.cores(&settings.ids)))
                    {
                        Some((w, p, cores)) => (
                            SetSpec {
                                mode: Mode::Realtime,
                                rate_hz: *rate_hz,
                                horizon_s: *seconds,
                                waits: *w,
                                pinning: p.name().into(),
                                cores,
                            },
                            "given with --best",
                        ),
                        // The sweep's best is measured again here, with repeats of its own,
                        // before it is reported as the best.
                        None => match best_other(&sweep, *rate_hz, &default) {
                            Some((_, s)) => (
                                SetSpec {
                                    horizon_s: *seconds,
                                    ..s.clone()
                                },
                                "best of the sweep other than the default, measured again",
                            ),
                            None => anyhow::bail!(
                                "no sweep result to pick the best from (run the sweep, or name \
                                 the configuration with --best)"
                            ),
                        },
                    },
                };
                println!(
                    "{head} {} ({why}), {repeats} pairs with its floor",
                    describe_set(&spec)
                );
                ctx.set_with_floor(
                    group::LONG,
                    &spec,
                    Some(why.to_string()),
                    &format!("-{seconds}s"),
                    *repeats,
                )
            }
            Job::Pair {
                spec,
                pinning,
                repeats,
            } => {
                let mode = if spec.paced { "realtime" } else { "lockstep" };
                let rate = if spec.paced { " 1kHz" } else { "" };
                println!(
                    "{head} iceoryx2 vs uds loop {mode}{rate} {} pin={pinning} {} ticks, {repeats} \
                     each, alternating",
                    spec.wait, spec.ticks
                );
                ctx.pair_alternating(spec, pinning, *repeats)
            }
        })();
        match result {
            Ok(rows) => {
                for e in rows {
                    println!("{head} = {}: {}", e.name, e.figures());
                    out.entries.push(e);
                }
            }
            Err(e) if e.is::<Interrupted>() => {
                println!("{head} ... interrupted");
                return Err(e);
            }
            Err(e) => {
                println!("{head} ... FAILED");
                eprintln!("adrc-bench: {head} failed: {e:#}");
                out.failures.push((head, format!("{e:#}")));
            }
        }
    }
    Ok(out)
}

/// What every run of a job needs.
struct JobCtx<'a> {
    settings: &'a RunSettings,
    index: usize,
    head: &'a str,
}

impl JobCtx<'_> {
    /// The prefix of run `r` (`tag` says which side) of this job: every run has its own.
    fn prefix(&self, tag: &str, r: u32) -> String {
        format!(
            "{}-{}-{tag}{}",
            self.settings.prefix_base,
            self.index,
            r + 1
        )
    }

    /// `spec` `repeats` times interleaved with its floor (floor first in each pair): the
    /// floor's row and the loop's, each the median of its runs, the loop's with its ratios.
    fn set_with_floor(
        &self,
        group: &str,
        spec: &SetSpec,
        note: Option<String>,
        suffix: &str,
        repeats: u32,
    ) -> Result<Vec<Entry>> {
        let name = set_name(spec, suffix);
        let floor_name = format!("{name}-floor");
        let mut runs: [Vec<Entry>; 2] = [Vec::new(), Vec::new()];
        for (r, turn) in interleaved(repeats) {
            if interrupted() {
                return Err(Interrupted.into());
            }
            let (kind, row, tag, slot) = match turn {
                Turn::First => (LoopKind::Floor, &floor_name, "f", 0),
                Turn::Second => (LoopKind::Adrc, &name, "a", 1),
            };
            let run_name = format!("{row}.r{}", r + 1);
            let run_dir = format!("runs/{row}/r{}", r + 1);
            let prefix = self.prefix(tag, r);
            progress(&format!(
                "{}   {} {}/{repeats}",
                self.head,
                kind.name(),
                r + 1
            ));
            let m = retried(self.settings.retries, || {
                run_set(
                    &self.settings.bins,
                    kind,
                    &spec.config(),
                    &prefix,
                    &self.settings.out.join(&run_dir),
                    self.settings.keep_csv,
                )
            })?;
            let mut e = set_entry(
                &m,
                run_name,
                group,
                spec,
                &prefix,
                note.clone(),
                &self.settings.out,
            )?;
            e.kind = kind.name().into();
            e.extra.insert("run_dir".into(), Value::from(run_dir));
            println!(" ... {}", e.figures());
            runs[slot].push(e);
        }
        let [floor_runs, real_runs] = runs;
        let ratios = floor_ratios(&floor_name, &real_runs, &floor_runs);
        let floor = aggregate(&floor_name, floor_runs);
        let mut real = aggregate(&name, real_runs);
        real.floor_ratio = Some(ratios);
        Ok(vec![floor, real])
    }

    /// The two-process loop over iceoryx2 and over sockets, alternating, `repeats` each.
    fn pair_alternating(
        &self,
        spec: &PairSpec,
        pinning: &'static str,
        repeats: u32,
    ) -> Result<Vec<Entry>> {
        let mut runs: [Vec<Entry>; 2] = [Vec::new(), Vec::new()];
        let mode = if spec.paced { "realtime" } else { "lockstep" };
        for (r, turn) in interleaved(repeats) {
            if interrupted() {
                return Err(Interrupted.into());
            }
            let (transport, tag, slot) = match turn {
                Turn::First => ("iceoryx2", "i", 0),
                Turn::Second => ("uds", "u", 1),
            };
            let spec = PairSpec {
                transport,
                ..spec.clone()
            };
            let row = pair_name(&spec, pinning);
            let run_name = format!("{row}.r{}", r + 1);
            let run_dir = format!("runs/{row}/r{}", r + 1);
            let prefix = self.prefix(tag, r);
            progress(&format!("{}   {transport} {}/{repeats}", self.head, r + 1));
            let m = retried(self.settings.retries, || {
                run_pair(
                    &self.settings.bins,
                    &spec,
                    &prefix,
                    &self.settings.out.join(&run_dir),
                )
            })?;
            copy_hgrm(&m.hgrm, &self.settings.out, &run_name)?;
            let mut e = Entry::new(&run_name, group::TRANSPORT, transport, mode);
            e.wait = spec.wait.to_string();
            e.pinning = pinning.to_string();
            e.rate_hz = spec.paced.then_some(1.0 / spec.period_s);
            e.prefix = Some(prefix.clone());
            let mut e = measured(&m, e);
            e.extra.insert("run_dir".into(), Value::from(run_dir));
            println!(" ... {}", e.figures());
            runs[slot].push(e);
        }
        let [iox, uds] = runs;
        let name = |s: &str| {
            pair_name(
                &PairSpec {
                    transport: if s == "i" { "iceoryx2" } else { "uds" },
                    ..spec.clone()
                },
                pinning,
            )
        };
        Ok(vec![aggregate(&name("i"), iox), aggregate(&name("u"), uds)])
    }
}

/// Other load above this (% of one CPU, steal included) over a run makes it disturbed: it is
/// repeated.
pub const DISTURBED_PERCENT: f64 = 15.0;
/// ... or above this in any one-second interval of the run.
pub const DISTURBED_PEAK_PERCENT: f64 = 40.0;

/// Other work on the machine during the run, steal included (the hypervisor running someone
/// else on our vCPUs is other work too), % of one CPU.
fn other_work(m: &Measured) -> f64 {
    m.foreign_cpu_percent + m.steal_total_percent()
}

fn disturbance(m: &Measured) -> f64 {
    other_work(m).max(m.foreign_cpu_peak_percent * DISTURBED_PERCENT / DISTURBED_PEAK_PERCENT)
}

fn is_disturbed(m: &Measured) -> bool {
    other_work(m) > DISTURBED_PERCENT || m.foreign_cpu_peak_percent > DISTURBED_PEAK_PERCENT
}

/// Runs `f` again, up to `retries` times, while other work on the machine disturbed the run
/// (more than [`DISTURBED_PERCENT`] of a CPU on average, steal included, or
/// [`DISTURBED_PEAK_PERCENT`] in some second); returns the least disturbed attempt.
fn retried(retries: u32, mut f: impl FnMut() -> Result<Measured>) -> Result<Measured> {
    let mut best: Option<Measured> = None;
    for attempt in 0..=retries {
        let mut m = f()?;
        m.extra.insert("attempts".into(), Value::from(attempt + 1));
        let disturbed = is_disturbed(&m);
        let (avg, peak) = (other_work(&m), m.foreign_cpu_peak_percent);
        if best
            .as_ref()
            .is_none_or(|b| disturbance(&m) < disturbance(b))
        {
            best = Some(m);
        }
        if !disturbed {
            break;
        }
        if attempt < retries {
            progress(&format!(
                " (disturbed: other work used {avg:.0}% of a CPU, {peak:.0}% at peak; again)"
            ));
        }
    }
    let mut m = best.expect("at least one attempt");
    let round = |v: f64| Value::from((v * 10.0).round() / 10.0);
    m.extra
        .insert("foreign_cpu_percent".into(), round(m.foreign_cpu_percent));
    m.extra.insert(
        "foreign_cpu_peak_percent".into(),
        round(m.foreign_cpu_peak_percent),
    );
    m.extra.insert(
        "steal_total_percent".into(),
        match m.steal_percent {
            Some(_) => round(m.steal_total_percent()),
            None => Value::Null,
        },
    );
    Ok(m)
}

fn progress(s: &str) {
    print!("{s}");
    let _ = std::io::stdout().flush();
}

fn copy_hgrm(from: &Path, out: &Path, name: &str) -> Result<()> {
    let to = out.join(format!("{name}.hgrm"));
    std::fs::copy(from, &to)
        .with_context(|| format!("copying {} to {}", from.display(), to.display()))?;
    Ok(())
}

fn set_entry(
    m: &Measured,
    name: String,
    group: &str,
    spec: &SetSpec,
    prefix: &str,
    note: Option<String>,
    out: &Path,
) -> Result<Entry> {
    copy_hgrm(&m.hgrm, out, &name)?;
    let (mode, rate) = match spec.mode {
        Mode::Realtime => ("realtime", Some(spec.rate_hz)),
        Mode::Lockstep => ("lockstep", None),
    };
    let mut e = Entry::new(&name, group, "iceoryx2", mode);
    e.wait = waits_name(&spec.waits);
    e.pinning.clone_from(&spec.pinning);
    e.rate_hz = rate;
    e.prefix = Some(prefix.to_string());
    e.note = note;
    Ok(measured(m, e))
}

fn floor_entry(ticks: u64, out: &Path) -> Result<Entry> {
    // SAFETY: getrusage on the calling process with a valid out-pointer.
    let cpu = || unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut ru);
        (ru.ru_utime.tv_sec as f64 + ru.ru_utime.tv_usec as f64 * 1e-6)
            + (ru.ru_stime.tv_sec as f64 + ru.ru_stime.tv_usec as f64 * 1e-6)
    };
    let (cpu0, wall0) = (cpu(), std::time::Instant::now());
    let f = crate::floor::measure(ticks)?;
    let cpu_percent = 100.0 * (cpu() - cpu0) / wall0.elapsed().as_secs_f64();
    let name = "in-process-floor".to_string();
    let path = out.join(format!("{name}.hgrm"));
    let mut w = std::io::BufWriter::new(std::fs::File::create(&path)?);
    f.per_batch.write_percentile_distribution(&mut w, 1000.0)?;
    w.flush()?;
    let mut extra = BTreeMap::new();
    extra.insert(
        "parts_mean_ns".into(),
        serde_json::json!({
            "plant_step": f.parts_ns[0],
            "controller": f.parts_ns[1],
            "observer": f.parts_ns[2],
        }),
    );
    extra.insert("batch_ticks".into(), Value::from(crate::floor::BATCH));
    Ok(Entry {
        name: name.clone(),
        group: group::FLOOR.into(),
        transport: "in-process".into(),
        processes: vec!["adrc-bench".into()],
        mode: "in-process".into(),
        wait: "none".into(),
        pinning: "none".into(),
        rate_hz: None,
        duration_s: f.elapsed_ns as f64 * 1e-9,
        ticks: f.ticks,
        latency_ns: f.per_batch.percentiles(),
        tick_rate_hz: f.ticks as f64 / (f.elapsed_ns as f64 * 1e-9),
        deadline_misses: 0,
        cpu_percent: BTreeMap::from([
            ("adrc-bench".into(), cpu_percent),
            ("total".into(), cpu_percent),
        ]),
        context_switches: BTreeMap::new(),
        hgrm: Some(format!("{name}.hgrm")),
        prefix: None,
        note: Some("ns per tick of the computation".into()),
        extra,
        kind: "computation".into(),
        spread: None,
        floor_ratio: None,
        repeats: Vec::new(),
    })
}
