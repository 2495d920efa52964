//! `run.mcap` read back with the mcap crate's reader: every channel has its JSON schema and
//! every message the schema's fields, one message per row on every per-tick channel, the
//! values those of `ticks.csv` and `timing.csv` to the last bit, the summary and statistics
//! records present, the log times as documented, the faults as events; a truncated log still
//! exports its valid rows. Also the `.hlog` interval logs against the `.hgrm` files and
//! `summary.json`'s min / mean / max against `timing.csv`.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use adrc_common::config::{Config, Law};
use adrc_common::flags;
use adrc_log::export::{export, Options};
use adrc_log::mcap::{simulated_ns, MCAP_FILE};
use adrc_log::ticks_csv::read_ticks;
use adrc_monitor::record::TickRecord;
use adrc_monitor::timing::TimingRow;
use adrc_sim::LoopSample;
use common::{short_config, TempDir};
use serde_json::Value;

const WITH_MCAP: Options = Options {
    figures: false,
    mcap: true,
};

/// The per-tick channels (every run) and the run's others.
const TICK_TOPICS: [&str; 7] = [
    "/state",
    "/reference",
    "/error",
    "/torque",
    "/estimate",
    "/disturbance",
    "/tf",
];

/// A message as read back: log time, publish time, sequence, the JSON.
#[derive(Debug)]
struct Msg {
    log_time: u64,
    publish_time: u64,
    sequence: u32,
    json: Value,
}

/// `run.mcap` read back.
struct Read {
    summary: mcap::Summary,
    /// topic → (schema name, schema encoding, schema, message encoding).
    channels: BTreeMap<String, (String, String, Value, String)>,
    messages: BTreeMap<String, Vec<Msg>>,
}

fn read_mcap(path: &Path) -> Read {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let summary = mcap::Summary::read(&bytes)
        .expect("a readable summary")
        .expect("a summary section");
    let mut channels = BTreeMap::new();
    for ch in summary.channels.values() {
        let schema = ch
            .schema
            .as_ref()
            .unwrap_or_else(|| panic!("{}: no schema", ch.topic));
        let parsed: Value = serde_json::from_slice(&schema.data).expect("a JSON schema");
        channels.insert(
            ch.topic.clone(),
            (
                schema.name.clone(),
                schema.encoding.clone(),
                parsed,
                ch.message_encoding.clone(),
            ),
        );
    }
    let mut messages: BTreeMap<String, Vec<Msg>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("a message stream") {
        let m = m.expect("a valid message");
        messages
            .entry(m.channel.topic.clone())
            .or_default()
            .push(Msg {
                log_time: m.log_time,
                publish_time: m.publish_time,
                sequence: m.sequence,
                json: serde_json::from_slice(&m.data).expect("a JSON message"),
            });
    }
    Read {
        summary,
        channels,
        messages,
    }
}

/// A JSON number, `null` as NaN (the writer's NaN).
fn f(v: &Value) -> f64 {
    if v.is_null() {
        f64::NAN
    } else {
        v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
    }
}

/// The same bits (NaN equal to NaN: `ticks.csv` writes one NaN).
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn assert_floats(json: &Value, want: &[f64], what: &str) {
    let got = json
        .as_array()
        .unwrap_or_else(|| panic!("{what}: not an array"));
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!(same(f(g), *w), "{what}: {g} is not {w:?}");
    }
}

/// The checks every `run.mcap` must pass: schemas, counts, statistics, chunks; returns it.
fn check_structure(read: &Read, rows: usize, timing: bool, faults: usize) {
    let mut topics: Vec<&str> = TICK_TOPICS.to_vec();
    topics.push("/faults");
    if timing {
        topics.push("/timing");
    }
    topics.sort_unstable();
    let have: Vec<&str> = read.channels.keys().map(String::as_str).collect();
    assert_eq!(have, topics, "the channels");
    for (topic, (name, encoding, schema, message_encoding)) in &read.channels {
        assert_eq!(encoding, "jsonschema", "{topic}");
        assert_eq!(message_encoding, "json", "{topic}");
        assert_eq!(schema["type"], "object", "{topic}");
        let want_name = if topic == "/tf" {
            "foxglove.FrameTransform"
        } else {
            name.as_str()
        };
        assert_eq!(name, want_name, "{topic}");
        // Every message has exactly the schema's fields.
        let mut props: Vec<&String> = schema["properties"]
            .as_object()
            .unwrap_or_else(|| panic!("{topic}: no properties"))
            .keys()
            .collect();
        props.sort();
        let required: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(required.len(), props.len(), "{topic}: every field required");
        for m in read.messages.get(topic).into_iter().flatten() {
            let mut keys: Vec<&String> = m.json.as_object().unwrap().keys().collect();
            keys.sort();
            assert_eq!(keys, props, "{topic}: {}", m.json);
        }
        let n = read.messages.get(topic).map_or(0, Vec::len);
        let want = if topic == "/faults" { faults } else { rows };
        assert_eq!(n, want, "{topic}: messages");
        // Sequence numbers count each channel's messages.
        for (i, m) in read.messages.get(topic).into_iter().flatten().enumerate() {
            assert_eq!(m.sequence as usize, i, "{topic}");
            assert_eq!(m.log_time, m.publish_time, "{topic}");
        }
    }
    let stats = read.summary.stats.as_ref().expect("a statistics record");
    let total: usize = read.messages.values().map(Vec::len).sum();
    assert_eq!(stats.message_count as usize, total);
    assert_eq!(stats.channel_count as usize, read.channels.len());
    for (id, ch) in &read.summary.channels {
        let counted = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        assert_eq!(
            counted as usize,
            read.messages.get(&ch.topic).map_or(0, Vec::len)
        );
    }
    assert!(!read.summary.chunk_indexes.is_empty(), "chunked");
    for c in &read.summary.chunk_indexes {
        assert_eq!(c.compression, "zstd");
        assert!(c.compressed_size < c.uncompressed_size, "compressed");
    }
}

/// Every per-tick message against its row of `ticks.csv`, to the last bit, and its log time.
fn check_values(read: &Read, ticks: &[TickRecord], time: impl Fn(usize) -> u64) {
    let msgs = |t: &str| &read.messages[t];
    for (i, r) in ticks.iter().enumerate() {
        let at = time(i);
        for topic in TICK_TOPICS {
            let m = &msgs(topic)[i];
            assert_eq!(m.log_time, at, "{topic} row {i}");
            if topic != "/tf" {
                assert_eq!(m.json["tick"], r.tick, "{topic} row {i}");
                assert!(same(f(&m.json["t_s"]), r.t_s), "{topic} row {i}");
            }
        }
        let s = &msgs("/state")[i].json;
        assert_floats(&s["q"], &r.q, "q");
        assert_floats(&s["omega_rad_s"], &r.omega_rad_s, "omega");
        let d = &msgs("/reference")[i].json;
        assert_floats(&d["q_d"], &r.q_d, "q_d");
        assert_floats(&d["omega_d_rad_s"], &r.omega_d_rad_s, "omega_d");
        let e = &msgs("/error")[i].json;
        assert_floats(&e["q_err"], &r.q_err, "q_err");
        assert_floats(&e["omega_e_rad_s"], &r.omega_e_rad_s, "omega_e");
        assert!(same(f(&e["beta_rad"]), r.error_angle_rad()));
        let t = &msgs("/torque")[i].json;
        assert_floats(&t["torque_nm"], &r.torque_nm, "torque");
        assert_eq!(t["flags"], r.flags, "flags");
        assert_eq!(t["has_torque"], r.has_torque());
        assert_eq!(t["deadline_missed"], r.flags & flags::DEADLINE_MISSED != 0);
        let z = &msgs("/estimate")[i].json;
        assert_floats(&z["zeta_hat_nm"], &r.zeta_hat_nm, "zeta_hat");
        let g = &msgs("/disturbance")[i].json;
        assert_floats(&g["disturbance_nm"], &r.disturbance_nm, "disturbance");
        assert_floats(&g["zeta_nm"], &r.zeta_nm, "zeta");
        // Foxglove's x, y, z, w of the scalar-first q.
        let tf = &msgs("/tf")[i].json;
        assert_eq!(tf["parent_frame_id"], "world");
        assert_eq!(tf["child_frame_id"], "body");
        let rot = &tf["rotation"];
        let xyzw = [f(&rot["x"]), f(&rot["y"]), f(&rot["z"]), f(&rot["w"])];
        assert_floats(
            &Value::from(xyzw.to_vec()),
            &[r.q[1], r.q[2], r.q[3], r.q[0]],
            "tf",
        );
        let ts = &tf["timestamp"];
        assert_eq!(
            ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap(),
            at
        );
    }
}

#[test]
fn an_in_process_run_reads_back_from_its_mcap_bit_for_bit() {
    let config = short_config(0.3);
    let dir = TempDir::new("mcap-sim");
    adrc_sim::write_run_log(&config, Law::Adrc, &dir.log()).unwrap();
    let done = export(dir.path(), WITH_MCAP).unwrap();
    assert!(
        done.files.contains(&dir.path().join(MCAP_FILE)),
        "{:?}",
        done.files
    );
    let ticks = read_ticks(&dir.path().join("ticks.csv")).unwrap();
    assert_eq!(ticks.len(), 301);
    let read = read_mcap(&dir.path().join(MCAP_FILE));
    check_structure(&read, ticks.len(), false, 0);
    // Simulated time: t_k in ns.
    check_values(&read, &ticks, |i| simulated_ns(ticks[i].t_s));
    assert_eq!(read.messages["/state"][300].log_time, 300_000_000);
    // With the ideal sensor of the defaults the measurement is the truth, bit for bit.
    for (i, r) in ticks.iter().enumerate() {
        let s = &read.messages["/state"][i].json;
        assert_floats(&s["measured_q"], &r.q, "measured q");
        assert_floats(&s["measured_omega_rad_s"], &r.omega_rad_s, "measured omega");
    }
    // The bounds beside the torque, for the ±Γ̄ lines.
    let t = &read.messages["/torque"][0].json;
    assert_floats(&t["bound_nm"], &config.vehicle.torque_limit_nm, "bound");
    let neg = config.vehicle.torque_limit_nm.map(|b| -b);
    assert_floats(&t["neg_bound_nm"], &neg, "-bound");
    // Without --mcap there is none.
    std::fs::remove_file(dir.path().join(MCAP_FILE)).unwrap();
    export(
        dir.path(),
        Options {
            figures: false,
            mcap: false,
        },
    )
    .unwrap();
    assert!(!dir.path().join(MCAP_FILE).exists());
}

#[test]
fn with_a_sensor_model_state_carries_the_truth_and_the_measurement() {
    let mut config = short_config(0.2);
    config.robustness.gyro_noise_rad_s = 0.01;
    config.robustness.gyro_bias_rad_s = [0.02, 0.0, -0.01];
    config.robustness.noise_seed = 7;
    config.robustness.measurement_delay_ticks = 2;
    let dir = TempDir::new("mcap-sensor");
    adrc_sim::write_run_log(&config, Law::Adrc, &dir.log()).unwrap();
    export(dir.path(), WITH_MCAP).unwrap();
    let ticks = read_ticks(&dir.path().join("ticks.csv")).unwrap();
    let read = read_mcap(&dir.path().join(MCAP_FILE));
    check_structure(&read, ticks.len(), false, 0);
    check_values(&read, &ticks, |i| simulated_ns(ticks[i].t_s));
    // Each State the loop published, in tick order: its truth is the row's, its measurement
    // what the controller was given.
    let states: Vec<_> = common::samples(&config, Law::Adrc)
        .into_iter()
        .filter_map(|s| match s {
            LoopSample::State(s) => Some(s),
            _ => None,
        })
        .collect();
    assert_eq!(states.len(), ticks.len());
    let mut apart = 0;
    for (i, s) in states.iter().enumerate() {
        let m = &read.messages["/state"][i].json;
        assert_floats(&m["q"], &s.true_q, "true q");
        assert_floats(&m["omega_rad_s"], &s.true_omega_rad_s, "true omega");
        assert_floats(&m["measured_q"], &s.q, "measured q");
        assert_floats(&m["measured_omega_rad_s"], &s.omega_rad_s, "measured omega");
        apart += usize::from(s.omega_rad_s != s.true_omega_rad_s);
    }
    assert_eq!(
        apart,
        states.len(),
        "a noisy, biased gyro never reads the truth"
    );
}

/// A multi-process realtime log of `config` with a controller gap (no Torque for ticks
/// `gap`), State(k) published every `spacing_ns`.
fn realtime_log(dir: &TempDir, config: &Config, gap: std::ops::Range<u64>, spacing_ns: u64) {
    let mut samples = common::stamped(&common::samples(config, Law::Adrc), EPOCH, T0, spacing_ns);
    samples.retain(|s| !matches!(s, LoopSample::Torque(t) if gap.contains(&t.header.tick)));
    for s in &mut samples {
        if let LoopSample::State(x) = s {
            let k = x.header.tick;
            if k > 0 && gap.contains(&(k - 1)) {
                x.header.flags |= flags::DEADLINE_MISSED | flags::TORQUE_HELD;
                x.prev_loop_latency_ns = 0;
            }
        }
    }
    let stamps = common::receive_ns(&samples);
    common::write_log(&dir.log(), config, &samples, |i| stamps[i]);
}

const EPOCH: u64 = 4242;
const T0: u64 = 9_000_000_000;
/// CLOCK_REALTIME − CLOCK_MONOTONIC of the run, as the plant announced it.
const OFFSET: u64 = 1_765_000_000_000_000_000;

fn announce(dir: &TempDir) {
    std::fs::create_dir_all(dir.path().join("logs")).unwrap();
    std::fs::write(
        dir.path().join("logs/plant.log"),
        format!(
            "plant: epoch {EPOCH}: ticks 0..=50, period 0.001 s (realtime), tick 0 at monotonic \
             {T0} ns, realtime {} ns\n",
            T0 + OFFSET
        ),
    )
    .unwrap();
}

#[test]
fn a_realtime_run_has_its_timing_and_faults_on_the_wall_clock() {
    let config = short_config(0.05);
    let dir = TempDir::new("mcap-rt");
    realtime_log(&dir, &config, 10..15, 1_000_000);
    announce(&dir);
    let done = export(dir.path(), WITH_MCAP).unwrap();
    assert!(
        done.warnings.iter().all(|w| !w.contains("announcement")),
        "{:?}",
        done.warnings
    );
    let ticks = read_ticks(&dir.path().join("ticks.csv")).unwrap();
    let timing: Vec<TimingRow> = std::fs::read_to_string(dir.path().join("timing.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| TimingRow::parse_csv(l).expect("a timing row"))
        .collect();
    assert_eq!((ticks.len(), timing.len()), (51, 51));
    // The controller's gap: lost at tick 10, recovered at 15, both seen in the samples.
    let faults = done.summary.faults.as_ref().unwrap();
    let e = faults.controller.episodes[0];
    assert_eq!((e.lost_tick, e.recovered_tick), (10, Some(15)));
    let read = read_mcap(&dir.path().join(MCAP_FILE));
    check_structure(&read, ticks.len(), true, 2);
    // Log times: the State's publication on CLOCK_REALTIME.
    check_values(&read, &ticks, |i| timing[i].state_publish_ns + OFFSET);
    assert!(!ticks[10].has_torque());
    assert!(f(&read.messages["/state"][10].json["q"][0]).is_finite());
    assert!(read.messages["/torque"][10].json["torque_nm"][0].is_null());
    for (i, row) in timing.iter().enumerate() {
        let m = &read.messages["/timing"][i].json;
        let opt = |v: &Value| v.as_u64();
        assert_eq!(m["epoch"], EPOCH);
        assert_eq!(m["tick"], row.tick);
        assert_eq!(m["state_publish_ns"], row.state_publish_ns);
        assert_eq!(opt(&m["controller_receive_ns"]), row.controller_receive_ns);
        assert_eq!(opt(&m["compute_ns"]), row.compute_ns);
        assert_eq!(opt(&m["torque_publish_ns"]), row.torque_publish_ns);
        assert_eq!(opt(&m["plant_receive_ns"]), row.plant_receive_ns);
        assert_eq!(opt(&m["loop_latency_ns"]), row.loop_latency_ns);
        assert_eq!(opt(&m["state_hop_ns"]), row.state_hop_ns);
        assert_eq!(opt(&m["torque_hop_ns"]), row.torque_hop_ns);
        assert_eq!(opt(&m["estimate_age_ns"]), row.estimate_age_ns);
        assert_eq!(m["tick_lateness_ns"], row.tick_lateness_ns);
    }
    let events: Vec<(String, String, u64, u64)> = read.messages["/faults"]
        .iter()
        .map(|m| {
            (
                m.json["event"].as_str().unwrap().to_string(),
                m.json["process"].as_str().unwrap().to_string(),
                m.json["tick"].as_u64().unwrap(),
                m.log_time,
            )
        })
        .collect();
    let at = |k: usize| timing[k].state_publish_ns + OFFSET;
    assert_eq!(
        events,
        [
            (String::from("lost"), String::from("controller"), 10, at(10)),
            (
                String::from("recovered"),
                String::from("controller"),
                15,
                at(15)
            ),
        ]
    );
    let meta = &read.messages;
    assert!(meta.contains_key("/timing"));
}

#[test]
fn a_truncated_log_still_exports_its_valid_rows_to_mcap() {
    let config = short_config(0.2);
    let dir = TempDir::new("mcap-cut");
    let samples = common::samples(&config, Law::QuaternionPd);
    let (ranges, bytes) = common::write_log(&dir.log(), &config, &samples, |_| 0);
    // Cut inside a record 60 % of the way in.
    let cut_record = &ranges[ranges.len() * 6 / 10];
    let cut = cut_record.start + (cut_record.end - cut_record.start) / 2;
    std::fs::write(dir.log(), &bytes[..cut]).unwrap();
    let done = export(dir.path(), WITH_MCAP).unwrap();
    assert!(done.log.is_damaged(), "{:?}", done.log);
    let ticks = read_ticks(&dir.path().join("ticks.csv")).unwrap();
    assert!(
        ticks.len() > 100 && ticks.len() < 150,
        "{} rows",
        ticks.len()
    );
    let read = read_mcap(&dir.path().join(MCAP_FILE));
    check_structure(&read, ticks.len(), false, 0);
    check_values(&read, &ticks, |i| simulated_ns(ticks[i].t_s));
}

/// The total count in an `.hgrm` file's footer.
fn hgrm_total(path: &Path) -> u64 {
    let text = std::fs::read_to_string(path).unwrap();
    let footer = text
        .lines()
        .find(|l| l.starts_with("#[Max"))
        .unwrap_or_else(|| panic!("{}: no footer", path.display()));
    footer
        .split("Total count")
        .nth(1)
        .and_then(|r| {
            r.trim_start_matches([' ', '='])
                .trim_end_matches(']')
                .trim()
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("{}: {footer}", path.display()))
}

/// An `.hlog` file's intervals: (start s, duration s, histogram).
fn read_hlog(path: &Path) -> Vec<(f64, f64, hdrhistogram::Histogram<u64>)> {
    use base64::Engine as _;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    let bytes = std::fs::read(path).unwrap();
    let mut de = hdrhistogram::serialization::Deserializer::new();
    IntervalLogIterator::new(&bytes)
        .filter_map(|e| match e.expect("a valid log line") {
            LogEntry::Interval(i) => Some(i),
            _ => None,
        })
        .map(|i| {
            let raw = base64::engine::general_purpose::STANDARD
                .decode(i.encoded_histogram())
                .unwrap();
            let h: hdrhistogram::Histogram<u64> =
                de.deserialize(&mut &raw[..]).expect("a histogram");
            (
                i.start_timestamp().as_secs_f64(),
                i.duration().as_secs_f64(),
                h,
            )
        })
        .collect()
}

#[test]
fn the_interval_logs_count_what_the_histograms_count_one_second_at_a_time() {
    // 51 ticks 55 ms apart: 2.75 s of run, three intervals.
    let spacing = 55_000_000;
    let config = short_config(0.05);
    let dir = TempDir::new("hlog");
    realtime_log(&dir, &config, 0..0, spacing);
    announce(&dir);
    export(
        dir.path(),
        Options {
            figures: false,
            mcap: false,
        },
    )
    .unwrap();
    for (hlog, hgrm) in [
        ("loop_latency.hlog", "loop_latency.hgrm"),
        ("tick_lateness.hlog", "tick_lateness.hgrm"),
    ] {
        let intervals = read_hlog(&dir.path().join(hlog));
        let total: u64 = intervals.iter().map(|(_, _, h)| h.len()).sum();
        assert_eq!(total, hgrm_total(&dir.path().join(hgrm)), "{hlog}");
        assert!(total >= 50, "{hlog}: {total}");
        let starts: Vec<(f64, f64)> = intervals.iter().map(|(s, d, _)| (*s, *d)).collect();
        assert_eq!(starts, [(0.0, 1.0), (1.0, 1.0), (2.0, 1.0)], "{hlog}");
        let text = std::fs::read_to_string(dir.path().join(hlog)).unwrap();
        // Interval 0 at the first State's publication on the wall clock.
        let start = (T0 + OFFSET) as f64 / 1e9;
        assert!(
            text.contains(&format!("#[StartTime: {start:.3} (seconds since epoch)]")),
            "{text}"
        );
    }
    // The lateness of tick k is in the second of State(k)'s publication.
    let intervals = read_hlog(&dir.path().join("tick_lateness.hlog"));
    let per_second: Vec<u64> = intervals.iter().map(|(_, _, h)| h.len()).collect();
    let want: Vec<u64> = (0..3u64)
        .map(|s| {
            (0..51u64)
                .filter(|k| k * spacing / 1_000_000_000 == s)
                .count() as u64
        })
        .collect();
    assert_eq!(per_second, want);
}

#[test]
fn summary_min_mean_max_are_those_of_timing_csv() {
    let config = short_config(0.05);
    let dir = TempDir::new("minmax");
    realtime_log(&dir, &config, 20..23, 1_000_000);
    export(
        dir.path(),
        Options {
            figures: false,
            mcap: false,
        },
    )
    .unwrap();
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let timing: Vec<TimingRow> = std::fs::read_to_string(dir.path().join("timing.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| TimingRow::parse_csv(l).unwrap())
        .collect();
    let check = |stats: &Value, values: Vec<u64>, what: &str| {
        assert!(!values.is_empty(), "{what}");
        let min = *values.iter().min().unwrap();
        let max = *values.iter().max().unwrap();
        let mean = values.iter().map(|&v| u128::from(v)).sum::<u128>() as f64 / values.len() as f64;
        assert_eq!(stats["min"].as_u64(), Some(min), "{what}: {stats}");
        assert_eq!(stats["mean"].as_f64(), Some(mean), "{what}: {stats}");
        // The max is the histogram's: its bucket's top, within 0.1 % (3 significant digits).
        let hist_max = stats["max"].as_u64().unwrap();
        assert!(
            hist_max >= max && hist_max as f64 <= max as f64 * 1.001,
            "{what}: max {hist_max} for {max}"
        );
        assert!(stats["p50"].as_u64().unwrap() >= min, "{what}");
    };
    let latencies: Vec<u64> = timing.iter().filter_map(|t| t.loop_latency_ns).collect();
    // The gap's three misses have no latency.
    assert_eq!(latencies.len(), 51 - 1 - 3);
    check(&summary["latency_ns"], latencies, "loop latency");
    let lateness: Vec<u64> = timing.iter().map(|t| t.tick_lateness_ns).collect();
    check(
        &summary["timing_ns"]["tick_lateness"],
        lateness,
        "tick lateness",
    );
}

/// An output that takes `left` bytes, then refuses every write.
struct FullDisk {
    inner: std::io::Cursor<Vec<u8>>,
    left: usize,
}

impl std::io::Write for FullDisk {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if buf.len() > self.left {
            return Err(std::io::Error::other("no space left (test)"));
        }
        self.left -= buf.len();
        self.inner.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for FullDisk {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

#[test]
fn an_output_that_fails_midway_ends_the_write_with_its_error() {
    // 3 001 rows: a dozen batches of the serializing thread and several chunks, so that the
    // failure finds the serializer with batches in flight (it must stop, not hang).
    let config = short_config(3.0);
    let dir = TempDir::new("mcap-full-disk");
    adrc_sim::write_run_log(&config, Law::Adrc, &dir.log()).unwrap();
    let replay = adrc_log::replay::replay(&dir.log()).unwrap();
    let summary = replay.recorder.signal_summary();
    let input = adrc_log::mcap::Input {
        rows: &replay.rows,
        summary: &summary,
        mode: "in-process",
        timing: false,
        time_base: &adrc_log::mcap::TimeBase::Simulated,
    };
    let whole = |left| FullDisk {
        inner: std::io::Cursor::new(Vec::new()),
        left,
    };
    let mut out = whole(usize::MAX);
    adrc_log::mcap::write_mcap(&mut out, &input).unwrap();
    let size = out.inner.get_ref().len();
    assert!(size > 100_000, "{size} bytes");
    for left in [0, 1_000, size / 3, size - 1] {
        let e = adrc_log::mcap::write_mcap(whole(left), &input).unwrap_err();
        assert!(
            e.to_string().contains("no space left"),
            "after {left} bytes: {e}"
        );
    }
}
