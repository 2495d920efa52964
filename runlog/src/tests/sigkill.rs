//! A writer killed by SIGKILL, without flushing: every record it appended is kept, or a valid
//! prefix that can be continued.
//!
//! The parent re-runs this test binary with only `sigkill_child` selected and the env var
//! set; the child appends, says so on stdout, and is killed by the parent.

use super::*;

const CHILD_PATH_ENV: &str = "ADRC_RUNLOG_TEST_CHILD_PATH";
const CHILD_TICKS_ENV: &str = "ADRC_RUNLOG_TEST_CHILD_TICKS";

/// Not a test on its own: the child process of the SIGKILL tests (returns at once otherwise).
/// With `ticks` = 0 it appends for ever, reporting every 1 000 ticks; else it appends `ticks`
/// ticks, reports, and sleeps.
#[test]
fn sigkill_child() {
    let Ok(path) = std::env::var(CHILD_PATH_ENV) else {
        return;
    };
    let ticks: u64 = std::env::var(CHILD_TICKS_ENV).unwrap().parse().unwrap();
    // A small preallocation: the child grows the file too.
    let mut log = RunLogWriter::create(&path, CONFIG, 4096).unwrap();
    let mut out = std::io::stdout();
    for k in 0.. {
        for r in &tick_records(k) {
            append(&mut log, r);
        }
        if (ticks == 0 && (k + 1) % 1_000 == 0) || k + 1 == ticks {
            writeln!(out, "CHILD-APPENDED {}", k + 1).unwrap();
            out.flush().unwrap();
        }
        if k + 1 == ticks {
            loop {
                std::thread::sleep(std::time::Duration::from_secs(1));
            }
        }
    }
}

/// Runs the child, waits until it has appended at least `wait_for` ticks, SIGKILLs it.
fn run_and_kill(path: &Path, ticks: u64, wait_for: u64) -> u64 {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "tests::sigkill::sigkill_child",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_PATH_ENV, path)
        .env(CHILD_TICKS_ENV, ticks.to_string())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    // Lines come through a thread so that a silent child fails the test instead of hanging it.
    // (libtest may print the child's report right after "test tests::sigkill::sigkill_child ... ".)
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in stdout.lines().map_while(Result::ok) {
            if let Some((_, n)) = line.split_once("CHILD-APPENDED ") {
                if tx.send(n.parse::<u64>().unwrap()).is_err() {
                    break;
                }
            }
        }
    });
    let mut reported = 0;
    while reported < wait_for {
        match rx.recv_timeout(std::time::Duration::from_secs(60)) {
            Ok(n) => reported = n,
            Err(_) => break,
        }
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(SIGKILL), "{status:?}");
    assert!(
        reported >= wait_for,
        "the child stopped reporting at {reported}"
    );
    reported
}

/// SIGKILL's number on Linux, every architecture.
const SIGKILL: i32 = 9;

#[test]
fn a_sigkilled_writer_leaves_every_record_it_appended() {
    let tmp = TempFile::new("sigkill");
    let ticks = 500;
    run_and_kill(&tmp.0, ticks, ticks);
    let (read, end) = read_file(&tmp.0);
    assert_identical(&read, &records(ticks));
    assert!(matches!(end, End::Clean { .. }), "{end:?}");
}

#[test]
fn a_writer_sigkilled_mid_stream_leaves_a_valid_prefix_that_can_be_continued() {
    let tmp = TempFile::new("sigkill-stream");
    let reported = run_and_kill(&tmp.0, 0, 20_000);
    let (read, end) = read_file(&tmp.0);
    assert!(
        read.len() as u64 >= PER_TICK as u64 * reported,
        "{} < {PER_TICK} × {reported}",
        read.len()
    );
    assert_identical(
        &read,
        &records(read.len().div_ceil(PER_TICK) as u64)[..read.len()],
    );
    assert!(
        matches!(end, End::Clean { .. } | End::TornTail { .. }),
        "{end:?}"
    );

    // As a restarted recorder does: a drain mark first (closing the drain the killed one may
    // have left open), then samples.
    let (mut log, resumed) = RunLogWriter::open_append(&tmp.0).unwrap();
    assert_eq!(resumed.offset(), end.offset());
    let more = [
        Record::Drain { receive_ns: 2 },
        Record::Estimate {
            sample: estimate(u64::MAX),
            receive_ns: 1,
        },
    ];
    for r in &more {
        append(&mut log, r);
    }
    drop(log);
    let (again, end) = read_file(&tmp.0);
    assert_identical(&again, &[read, more.to_vec()].concat());
    assert!(matches!(end, End::Clean { .. }), "{end:?}");
}
