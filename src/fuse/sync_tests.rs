//! Tests of frame synchronisation on virtual time: clock offsets below and above the
//! tolerance, drift, a lagging stream, a dead sensor, three streams, bounds and errors.

use super::*;
use crate::fuse::synthetic::blank_scan;
use crate::time::{ClockSource, Stamp};

const P: i64 = 50_000_000;
const MS: i64 = 1_000_000;

fn scan(sensor: u16, frame_id: u32, t: i64) -> Scan {
    let stamp = Stamp::new(Timestamp::from_ns(t), 1_000, ClockSource::Ptp);
    blank_scan(sensor, frame_id, stamp, 4, vec![1.0, -1.0], P)
}

/// Frames of stream s at the given stamps, each arriving one period after its stamp
/// (frame assembled) plus 3 ms transport.
fn stream(s: u16, stamps: impl IntoIterator<Item = i64>) -> Vec<(i64, Scan)> {
    stamps
        .into_iter()
        .enumerate()
        .map(|(k, t)| (t + P + 3 * MS, scan(s, k as u32, t)))
        .collect()
}

/// Replays arrivals in time order with the loop clock = arrival time, polling after each
/// push until nothing is decided; then runs the clock far ahead.
fn run(sync: &mut FrameSync, streams: Vec<Vec<(i64, Scan)>>) -> Vec<SyncedSet> {
    let mut events: Vec<(i64, usize, Scan)> = streams
        .into_iter()
        .enumerate()
        .flat_map(|(s, v)| v.into_iter().map(move |(a, sc)| (a, s, sc)))
        .collect();
    events.sort_by_key(|e| (e.0, e.1));
    let mut out = Vec::new();
    for (arrival, s, sc) in events {
        let now = Timestamp::from_ns(arrival);
        // The loop also wakes at the stage's deadline before handling this arrival.
        while let Some(d) = sync.poll_timeout().filter(|d| *d <= now) {
            let Some(set) = sync.poll(d.max(Timestamp::from_ns(0))) else {
                break;
            };
            out.push(set);
        }
        sync.push(s, sc).unwrap();
        while let Some(set) = sync.poll(now) {
            out.push(set);
        }
    }
    while let Some(set) = sync.poll(Timestamp::from_ns(i64::MAX / 2)) {
        out.push(set);
    }
    out
}

fn ids(set: &SyncedSet) -> Vec<Option<u32>> {
    set.scans
        .iter()
        .map(|s| s.as_ref().map(|s| s.frame_id))
        .collect()
}

fn two() -> FrameSync {
    FrameSync::new(2, SyncConfig::for_period(P)).unwrap()
}

#[test]
fn constant_offset_below_tolerance_pairs_same_index() {
    let mut sync = two();
    let a = stream(0, (0..20).map(|k| 1_000 * MS + k * P));
    let b = stream(1, (0..20).map(|k| 1_000 * MS + k * P + 20 * MS));
    let sets = run(&mut sync, vec![a, b]);
    assert_eq!(sets.len(), 20);
    for (k, set) in sets.iter().enumerate() {
        assert_eq!(ids(set), vec![Some(k as u32), Some(k as u32)]);
        assert_eq!(set.pair_error_ns, 20 * MS);
        assert_eq!(set.reference, Timestamp::from_ns(1_000 * MS + k as i64 * P));
        assert_eq!(set.seq, k as u64);
    }
    let c = sync.counters();
    assert_eq!((c.sets, c.complete_sets, c.partial_sets), (20, 20, 0));
    assert!(
        c.streams
            .iter()
            .all(|s| s.dropped() == 0 && s.emitted == 20)
    );
}

#[test]
fn constant_offset_above_tolerance_pairs_nearest_frame() {
    // B is 30 ms behind A: B_k is nearer to A_{k+1} (20 ms) than to A_k (30 ms).
    let mut sync = two();
    let a = stream(0, (0..20).map(|k| k * P));
    let b = stream(1, (0..20).map(|k| k * P + 30 * MS));
    let sets = run(&mut sync, vec![a, b]);
    assert_eq!(
        sync.counters().streams[0].dropped_stale,
        1,
        "A_0 has no partner"
    );
    let complete: Vec<_> = sets.iter().filter(|s| s.is_complete()).collect();
    assert_eq!(complete.len(), 19);
    for (k, set) in complete.iter().enumerate() {
        assert_eq!(ids(set), vec![Some(k as u32 + 1), Some(k as u32)]);
        assert_eq!(set.pair_error_ns, 20 * MS);
    }
    // The last B frame has no A successor: it goes out alone after the timeout.
    assert_eq!(ids(sets.last().unwrap()), vec![None, Some(19)]);
}

#[test]
fn full_period_tolerance_pairs_with_the_wrong_frame() {
    // The paper's rule (< 50 ms at 20 Hz) accepts A_k + B_k 30 ms apart although
    // A_{k+1} is only 20 ms from B_k: why the default is half a period.
    let cfg = SyncConfig {
        tolerance_ns: P,
        ..SyncConfig::for_period(P)
    };
    let mut sync = FrameSync::new(2, cfg).unwrap();
    let a = stream(0, (0..10).map(|k| k * P));
    let b = stream(1, (0..10).map(|k| k * P + 30 * MS));
    let sets = run(&mut sync, vec![a, b]);
    assert!(sets.iter().all(|s| s.pair_error_ns == 30 * MS));
    assert_eq!(ids(&sets[3]), vec![Some(3), Some(3)]);
}

#[test]
fn drifting_clock_keeps_nearest_pairs_without_accumulating() {
    // B runs 0.2 % slow: 100 us more per frame, sweeping through two full periods.
    let mut sync = two();
    let n = 1_000;
    let ta: Vec<i64> = (0..n).map(|k| 10 * MS + k * P).collect();
    let tb: Vec<i64> = (0..n)
        .map(|k| 10 * MS + k * (P + P / 500) + 7 * MS)
        .collect();
    let sets = run(
        &mut sync,
        vec![stream(0, ta.clone()), stream(1, tb.clone())],
    );
    let mut complete = 0;
    for set in &sets {
        let [Some(a), Some(b)] = [&set.scans[0], &set.scans[1]] else {
            continue;
        };
        complete += 1;
        let err = (a.stamp.t.ns() - b.stamp.t.ns()).abs();
        assert_eq!(set.pair_error_ns, err);
        assert!(err < P / 2, "pair error {err} at set {}", set.seq);
        // The pair is the nearest one: no B frame is closer to this A frame.
        let nearest = tb.iter().map(|t| (t - a.stamp.t.ns()).abs()).min().unwrap();
        assert_eq!(err, nearest);
    }
    // About one frame of either stream is lost per half period of slip (at the flips).
    let dropped: u64 = sync.counters().streams.iter().map(|s| s.dropped()).sum();
    assert!(complete >= 990, "{complete} complete sets");
    assert!(dropped <= 6, "{dropped} dropped");
}

#[test]
fn lagging_stream_skips_ahead() {
    let cfg = SyncConfig {
        queue_depth: 8,
        ..SyncConfig::for_period(P)
    };
    let mut sync = FrameSync::new(2, cfg).unwrap();
    for k in 0..6u32 {
        sync.push(0, scan(0, k, i64::from(k) * P)).unwrap();
    }
    for k in 3..6u32 {
        sync.push(1, scan(1, k, i64::from(k) * P + MS)).unwrap();
    }
    let now = Timestamp::from_ns(6 * P);
    let sets: Vec<_> = std::iter::from_fn(|| sync.poll(now)).collect();
    assert_eq!(sets.len(), 3);
    for (set, k) in sets.iter().zip(3..) {
        assert_eq!(ids(set), vec![Some(k), Some(k)]);
        assert_eq!(set.pair_error_ns, MS);
    }
    assert_eq!(sync.counters().streams[0].dropped_stale, 3);
    assert_eq!(sync.counters().streams[1].dropped(), 0);
}

#[test]
fn late_frames_after_timeout_are_dropped_then_pairing_resumes() {
    let mut sync = two();
    let a = stream(0, (0..12).map(|k| k * P));
    // B's frames 2..6 arrive 400 ms late (after their sets went out without B).
    let b: Vec<_> = stream(1, (0..12).map(|k| k * P + 2 * MS))
        .into_iter()
        .map(|(arr, s)| match s.frame_id {
            2..=6 => (arr + 400 * MS, s),
            _ => (arr, s),
        })
        .collect();
    let sets = run(&mut sync, vec![a, b]);
    assert_eq!(sets.len(), 12);
    for (k, set) in sets.iter().enumerate() {
        let k = k as u32;
        let expect_b = if (2..=6).contains(&k) { None } else { Some(k) };
        assert_eq!(ids(set), vec![Some(k), expect_b], "set {k}");
    }
    assert!(sync.counters().streams[1].dropped_stale >= 4);
}

#[test]
fn dead_sensor_times_out_without_stalling_others() {
    let mut sync = two();
    let cfg = *sync.config();
    let a = stream(0, (0..30).map(|k| k * P));
    let b = stream(1, (0..10).map(|k| k * P + 4 * MS));
    let arrivals: Vec<i64> = a.iter().map(|(arr, _)| *arr).collect();
    let mut sets = Vec::new();
    let mut events: Vec<_> = a.into_iter().map(|e| (e, 0)).collect();
    events.extend(b.into_iter().map(|e| (e, 1)));
    events.sort_by_key(|((arr, _), s)| (*arr, *s));
    let step = MS;
    let mut now = 0;
    let mut ev = events.into_iter().peekable();
    // Loop with a 1 ms tick, as the processing thread would.
    while now < arrivals[29] + 4 * P {
        while ev.peek().is_some_and(|((arr, _), _)| *arr <= now) {
            let ((_, sc), s) = ev.next().unwrap();
            sync.push(s, sc).unwrap();
        }
        while let Some(set) = sync.poll(Timestamp::from_ns(now)) {
            sets.push((now, set));
        }
        now += step;
    }
    assert_eq!(sets.len(), 30);
    for (k, (emitted_at, set)) in sets.iter().enumerate() {
        let k = k as u32;
        let a = set.scans[0].as_ref().unwrap();
        assert_eq!(a.frame_id, k);
        if k < 10 {
            assert!(set.is_complete());
        } else {
            assert_eq!(set.missing().collect::<Vec<_>>(), vec![1]);
            // Out exactly at the deadline (within one tick), never later.
            let late = emitted_at - a.stamp.t.ns() - cfg.timeout_ns;
            assert!((0..step).contains(&late), "set {k} late by {late}");
        }
    }
    let c = sync.counters();
    assert_eq!((c.complete_sets, c.partial_sets), (10, 20));
    assert_eq!(c.streams[1].missing, 20);
}

#[test]
fn three_streams() {
    let mut sync = FrameSync::new(3, SyncConfig::for_period(P)).unwrap();
    let a = stream(0, (0..15).map(|k| 100 * MS + k * P));
    let b = stream(1, (0..15).map(|k| 108 * MS + k * P));
    // C dies after frame 9.
    let c = stream(2, (0..10).map(|k| 88 * MS + k * P));
    let sets = run(&mut sync, vec![a, b, c]);
    assert_eq!(sets.len(), 15);
    for (k, set) in sets.iter().enumerate() {
        let k = k as u32;
        if k < 10 {
            assert_eq!(ids(set), vec![Some(k), Some(k), Some(k)]);
            assert_eq!(set.pair_error_ns, 20 * MS);
            assert_eq!(set.reference.ns(), 88 * MS + i64::from(k) * P);
        } else {
            assert_eq!(ids(set), vec![Some(k), Some(k), None]);
            assert_eq!(set.pair_error_ns, 8 * MS);
        }
    }
}

#[test]
fn bounded_queue_drops_oldest() {
    let mut sync = two();
    for k in 0..6u32 {
        sync.push(0, scan(0, k, i64::from(k) * P)).unwrap();
    }
    assert_eq!(sync.counters().streams[0].dropped_overflow, 2);
    sync.push(1, scan(1, 0, 2 * P)).unwrap();
    let set = sync.poll(Timestamp::from_ns(3 * P)).unwrap();
    assert_eq!(ids(&set), vec![Some(2), Some(0)]);
}

#[test]
fn poll_timeout_says_when_to_run() {
    let mut sync = two();
    assert_eq!(sync.poll_timeout(), None);
    sync.push(0, scan(0, 0, P)).unwrap();
    let deadline = Timestamp::from_ns(P + 2 * P);
    assert_eq!(sync.poll_timeout(), Some(deadline));
    assert!(sync.poll(Timestamp::from_ns(deadline.ns() - 1)).is_none());
    sync.push(1, scan(1, 0, P + MS)).unwrap();
    assert_eq!(sync.poll_timeout(), Some(Timestamp::from_ns(P)));
    assert!(sync.poll(Timestamp::from_ns(P)).unwrap().is_complete());
    assert_eq!(sync.poll_timeout(), None);
}

#[test]
fn stale_and_out_of_order_frames_are_counted() {
    let mut sync = two();
    sync.push(0, scan(0, 1, 2 * P)).unwrap();
    sync.push(0, scan(0, 0, P)).unwrap();
    assert_eq!(sync.counters().streams[0].dropped_stale, 1);
    sync.push(1, scan(1, 1, 2 * P)).unwrap();
    assert!(sync.poll(Timestamp::from_ns(3 * P)).is_some());
    // B's frame older than the set that just went out.
    sync.push(1, scan(1, 0, 2 * P - MS)).unwrap();
    assert_eq!(sync.counters().streams[1].dropped_stale, 1);
    assert_eq!(sync.counters().streams[1].received, 2);
}

#[test]
fn bad_config_and_stream_are_errors() {
    assert_eq!(
        FrameSync::new(0, SyncConfig::for_period(P)).unwrap_err(),
        SyncError::NoStreams
    );
    let cfg = SyncConfig {
        tolerance_ns: 0,
        ..SyncConfig::for_period(P)
    };
    assert!(matches!(
        FrameSync::new(2, cfg),
        Err(SyncError::NotPositive {
            field: "tolerance_ns",
            ..
        })
    ));
    let mut sync = two();
    assert_eq!(
        sync.push(2, scan(0, 0, 0)),
        Err(SyncError::UnknownStream {
            stream: 2,
            n_streams: 2
        })
    );
}
