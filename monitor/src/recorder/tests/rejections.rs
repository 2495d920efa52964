//! Samples the recorder refuses (non-finite, stale, duplicate) and how their counts add up,
//! also across a monitor taking over: a rejected sample must never reach a row.

use super::*;

#[test]
fn a_monitor_taking_over_keeps_the_earlier_rejections_and_adds_its_own() {
    let c = Config::default();
    let mut first = Recorder::new(&c);
    first.on_state(state(EPOCH, 0));
    let mut nan = state(EPOCH, 1);
    nan.q[0] = f64::NAN;
    first.on_state(nan);
    first.on_state(state(EPOCH, 0));
    assert_eq!(first.rejected().monitor, 2);
    let handed = first.handover();
    assert_eq!(handed.monitor_rejected, 2);

    let mut second = Recorder::new(&c);
    second.take_over(&handed, Some((0, 0.0)));
    assert_eq!(second.rejected().monitor, 2);
    second.on_state(state(EPOCH, 300));
    second.on_state(state(EPOCH, 299));
    assert_eq!(second.rejected().monitor, 3);
    // Handed on again, the total, not the total plus the earlier part once more.
    assert_eq!(second.handover().monitor_rejected, 3);
}

#[test]
fn bad_samples_are_rejected_counted_and_never_recorded() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    let mut rows = Vec::new();
    r.on_state(state(EPOCH, 0));
    let mut nan = state(EPOCH, 1);
    nan.q[0] = f64::NAN;
    assert_eq!(r.on_state(nan), Verdict::Reject(Rejection::NonFinite));
    r.on_state(state(EPOCH, 1));
    assert_eq!(
        r.on_state(state(EPOCH, 1)),
        Verdict::Reject(Rejection::OutOfOrder)
    );
    assert_eq!(
        r.on_state(state(EPOCH, 0)),
        Verdict::Reject(Rejection::OutOfOrder)
    );
    r.on_torque(torque(EPOCH, 0));
    let mut bad = torque(EPOCH, 1);
    bad.torque_nm[0] = f64::INFINITY;
    assert_eq!(r.on_torque(bad), Verdict::Reject(Rejection::NonFinite));
    assert_eq!(
        r.on_torque(torque(EPOCH, 0)),
        Verdict::Reject(Rejection::OutOfOrder)
    );
    let mut e = estimate(EPOCH, 1);
    e.eta2[1] = f64::NAN;
    assert_eq!(r.on_estimate(e), Verdict::Reject(Rejection::NonFinite));
    // Samples of an older epoch.
    assert_eq!(
        r.on_state(state(EPOCH - 1, 7)),
        Verdict::Reject(Rejection::StaleEpoch)
    );
    r.on_torque(torque(EPOCH, 1));
    rows.extend(r.poll());
    rows.extend(r.finish());
    assert_eq!(ticks(&rows), vec![0, 1]);
    assert!(rows
        .iter()
        .all(|row| row.record.q[0] == 1.0 && row.has_torque));
    assert_eq!(rows[1].record.torque_nm, torque(EPOCH, 1).torque_nm);
    let s = r.summary();
    assert_eq!(s.rejected_samples, 7);
    assert_eq!(s.rejected_by.unwrap().monitor, 7);
    assert_eq!(s.lost_ticks, Some(0));
}

#[test]
fn rejected_totals_are_summed_from_the_headers() {
    let c = Config::default();
    let mut r = Recorder::new(&c);
    for k in 0..4u64 {
        let mut s = state(EPOCH, k);
        s.header.rejected_samples = k as u32; // the plant's count rises to 3
        r.on_state(s);
        let mut t = torque(EPOCH, k);
        t.header.rejected_samples = 5;
        r.on_torque(t);
        let mut e = estimate(EPOCH, k);
        // The observer restarted after tick 1: its count went 4, 4, then 1, 2.
        e.header.rejected_samples = if k < 2 { 4 } else { k as u32 - 1 };
        r.on_estimate(e);
    }
    let mut dup = state(EPOCH, 3);
    dup.header.rejected_samples = 1000; // rejected: its header is not believed
    r.on_state(dup);
    r.poll();
    r.finish();
    let by = r.rejected();
    assert_eq!(
        by,
        RejectedBy {
            plant: 3,
            controller: 5,
            observer: 4 + 2,
            monitor: 1
        }
    );
    assert_eq!(r.summary().rejected_samples, 3 + 5 + 6 + 1);
}
