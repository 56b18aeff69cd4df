//! Human-readable text for `inspect` and the end-of-run summaries.

use std::fmt::Write;
use std::time::Duration;

use twinfuse::pipeline::ProcessorSummary;
use twinfuse::pipeline::inspect::InspectReport;
use twinfuse::pipeline::serial_inspect::SerialInspectReport;

pub fn inspect_text(r: &InspectReport) -> String {
    let mut s = String::new();
    for c in &r.captures {
        let _ = writeln!(
            s,
            "capture {}: {} records, {} UDP datagrams ({} fragments -> {} reassembled, {} timed out), {} malformed, {} not UDP",
            c.file,
            c.records,
            c.datagrams,
            c.fragments,
            c.reassembled,
            c.reassembly_timed_out,
            c.malformed,
            c.not_udp
        );
        for e in &c.errors {
            let _ = writeln!(s, "  error at byte offset {}: {}", e.offset, e.message);
        }
    }
    let _ = writeln!(s, "streams:");
    for st in &r.streams {
        let sizes: Vec<String> = st
            .sizes
            .iter()
            .map(|(k, v)| format!("{k} B x{v}"))
            .collect();
        let _ = writeln!(
            s,
            "  {} -> port {}: {} datagrams ({})",
            st.src_ip,
            st.dst_port,
            st.datagrams,
            sizes.join(", ")
        );
    }
    for se in &r.sensors {
        let mode = if se.timestamp_mode.is_empty() {
            "timestamp_mode not in metadata"
        } else {
            se.timestamp_mode.as_str()
        };
        let _ = writeln!(
            s,
            "sensor {} ({} sn {} fw {}): {} / IMU {}, {}x{} @ {} Hz, {}, lidar port {} ({} B), IMU port {}",
            se.name,
            se.prod_line,
            se.prod_sn,
            se.fw_rev,
            se.lidar_profile,
            se.imu_profile,
            se.pixels_per_column,
            se.columns_per_frame,
            se.fps,
            mode,
            se.lidar_port,
            se.lidar_packet_size,
            se.imu_port
        );
        let _ = writeln!(
            s,
            "  packets: lidar {}, IMU {} ({} bad); errors: crc {}, size {}, type {}, column {}, id mismatch {}; missing {}, late {}, duplicate {}; restarts {}, frame_id wraps {}",
            se.lidar_packets,
            se.imu_packets,
            se.imu_errors,
            se.crc_errors,
            se.size_errors,
            se.type_errors,
            se.column_errors,
            se.id_mismatch,
            se.missing_packets,
            se.late_dropped,
            se.duplicates_dropped,
            se.restarts,
            se.frame_id_wraps
        );
        let c = &se.clock;
        let _ = writeln!(
            s,
            "  clock: {}{}",
            c.source,
            match (c.offset_ns, c.skew_ppm, c.sigma_ns) {
                (Some(o), Some(k), Some(g)) => format!(
                    ", host - sensor offset {:.6} s, skew {k:.2} ppm, sigma {:.1} us",
                    o * 1e-9,
                    g * 1e-3
                ),
                _ => match (c.host_offset_ns, c.host_skew_ppm) {
                    (Some(o), Some(k)) => format!(
                        "; host receive - sensor time {:.6} s, skew {k:.2} ppm (monitor)",
                        o * 1e-9
                    ),
                    _ => String::new(),
                },
            }
        );
        let _ = writeln!(
            s,
            "  host clock: {}, sigma {:.3} ms; clock faults: steps {}, suspect {}, sync losses {}",
            c.host_sync,
            c.host_sigma_ns as f64 * 1e-6,
            c.steps,
            c.suspects,
            c.sync_losses
        );
        let _ = writeln!(
            s,
            "  {:>10} {:>6} {:>7} {:>14} {:>9} {:>20} {:>20} {:>5} {:>7} {:>4} {:>22} {:>10}  clock",
            "frame_id",
            "cols",
            "missing",
            "range_sum_mm",
            "nonzero",
            "first_col_ts",
            "last_col_ts",
            "alert",
            "thermal",
            "shot",
            "stamp_tai",
            "sigma_us"
        );
        for f in &se.frames {
            let t = &f.telemetry;
            let _ = writeln!(
                s,
                "  {:>10} {:>6} {:>7} {:>14} {:>9} {:>20} {:>20} {:>#5x} {:>4}/{:<2} {:>4} {:>22} {:>10.1}  {}",
                f.frame_id,
                f.valid_columns,
                f.missing_packets,
                f.range_sum_mm,
                f.range_nonzero,
                t.first_column_ts,
                t.last_column_ts,
                t.alert_flags,
                t.thermal_shutdown,
                t.countdown_thermal_shutdown,
                t.shot_limiting,
                twinfuse::time::Timestamp::from_ns(f.stamp_tai_ns).to_string(),
                f.stamp_sigma_ns as f64 * 1e-3,
                clock_words(f.clock_source, f.clock_flags)
            );
        }
    }
    if r.unrouted_datagrams > 0 {
        let _ = writeln!(s, "datagrams no sensor claimed: {}", r.unrouted_datagrams);
    }
    s
}

/// "ptp", "free_running+converging", ... for the frame table.
fn clock_words(source: twinfuse::time::ClockSource, flags: twinfuse::time::ClockFlags) -> String {
    let mut w = serde_json::to_value(source)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default();
    for f in flags.names() {
        w.push('+');
        w.push_str(f);
    }
    w
}

fn ms(d: Duration, n: u64) -> f64 {
    if n == 0 {
        0.0
    } else {
        d.as_secs_f64() * 1e3 / n as f64
    }
}

pub fn serial_inspect_text(r: &SerialInspectReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "serial log {} ({:?}, {} bytes)", r.file, r.kind, r.bytes);
    for m in &r.messages {
        let span = match (m.first_offset, m.last_offset) {
            (Some(a), Some(b)) => format!(" (bytes {a}..{b})"),
            _ => String::new(),
        };
        let _ = writeln!(s, "  {} {} {}: {}{span}", m.protocol, m.id, m.name, m.count);
    }
    for d in &r.data_ids {
        let _ = writeln!(
            s,
            "    {} {} {} {}: {}",
            d.id,
            d.name,
            d.precision.as_deref().unwrap_or(""),
            d.frame.as_deref().unwrap_or(""),
            d.count
        );
    }
    let e = &r.errors;
    let _ = writeln!(
        s,
        "  errors: checksum {}, skipped {} runs ({} bytes), length {}, truncated {}, data {}, message {}, unknown packets {}",
        e.checksum,
        e.skipped_runs,
        e.skipped_bytes,
        e.length,
        e.truncated,
        e.data,
        e.message,
        e.unknown_packets
    );
    for x in &r.error_list {
        let _ = writeln!(s, "    at byte {}: {}", x.offset, x.message);
    }
    for (label, t) in [("first", &r.first), ("last", &r.last)] {
        if let Some(t) = t {
            let _ = writeln!(
                s,
                "  {label}: SampleTimeFine {:?}, UTC {} (valid {:?}), TAI ns {:?}",
                t.sample_time_fine,
                t.utc.as_deref().unwrap_or("-"),
                t.utc_valid,
                t.tai_ns
            );
        }
    }
    let n = &r.nav;
    let _ = writeln!(
        s,
        "  nav: {} samples, {} stamped by device GNSS/UTC time, {} by the sample counter, {} unstamped; {} attitudes, {} IMU, {} fixes",
        n.samples,
        n.stamped_gnss_time,
        n.stamped_sample_time,
        n.unstamped,
        n.attitudes,
        n.imu_samples,
        n.fixes
    );
    s
}

pub fn run_summary(p: &ProcessorSummary) -> String {
    let mut s = String::new();
    let scans: u64 = p.sensor_reports.iter().map(|r| r.stats.scans).sum();
    let _ = writeln!(
        s,
        "datagrams {} (unrouted {}), scans {scans}, decode {:.3} ms/scan",
        p.datagrams,
        p.unrouted,
        ms(p.decode_time, scans)
    );
    for r in &p.sensor_reports {
        let a = &r.assembler;
        let _ = writeln!(
            s,
            "  {}: lidar {} pkts ({} errors), IMU {}, scans {}, missing pkts {}, crc errors {}, size errors {}",
            r.name,
            r.stats.lidar_packets,
            r.stats.lidar_errors,
            r.stats.imu_packets,
            r.stats.scans,
            a.missing_packets,
            a.crc_errors,
            a.size_errors
        );
    }
    for d in &p.serial {
        let st = &d.stats;
        let _ = writeln!(
            s,
            "  serial {} ({:?}): {} B in {} chunks, {} session(s); {} samples -> {} attitudes, {} IMU, {} fixes, {} unstamped; errors: framing {}, data {}, message {}; configured {} ok / {} failed",
            d.name,
            d.kind,
            st.bytes,
            st.chunks,
            st.sessions,
            st.nav.samples,
            st.nav.attitudes,
            st.nav.imu_samples,
            st.nav.fixes,
            st.nav.unstamped,
            st.framing_errors,
            st.data_errors,
            st.message_errors,
            st.configured_ok,
            st.configured_failed
        );
    }
    if !p.serial.is_empty() {
        let o = &p.nav_order;
        let _ = writeln!(
            s,
            "  nav records {} ({} late, {} released early)",
            o.released, o.late, o.overflow
        );
    }
    if let Some(r) = &p.roadside {
        let _ = writeln!(
            s,
            "roadside: {} fixed / {} probe frames; guaranteed {} (position {}, time {}); refused: base map {}, nav {}, no fixed frame {}, period {}, not identified {}, position {}, time {}; integrated {} static + {} dynamic points; output errors {}",
            r.fixed_frames,
            r.mobile_frames,
            r.guaranteed,
            r.position_guaranteed,
            r.time_guaranteed,
            r.no_base_map,
            r.no_nav,
            r.no_fixed_frame,
            r.period_mismatch,
            r.not_identified,
            r.position_not_guaranteed,
            r.time_not_guaranteed,
            r.integrated_static_points,
            r.integrated_dynamic_points,
            r.output_errors
        );
    }
    if let (Some(f), Some(t)) = (&p.fusion, &p.stage_times) {
        let mean_pair = if f.complete > 0 {
            f.pair_error_ns_sum as f64 / f.complete as f64 * 1e-6
        } else {
            0.0
        };
        let fill_ratio = if f.pixels > 0 {
            f.filled as f64 / f.pixels as f64
        } else {
            0.0
        };
        let _ = writeln!(
            s,
            "fused frames {} ({} complete, {} partial); pairing error mean {mean_pair:.3} ms, max {:.3} ms; measured {:.1} %, filled {:.2} %",
            f.frames,
            f.complete,
            f.partial,
            f.pair_error_ns_max as f64 * 1e-6,
            100.0 * f.measured as f64 / f.pixels.max(1) as f64,
            100.0 * fill_ratio
        );
        let _ = writeln!(
            s,
            "stage times per frame: merge + fill {:.3} ms (one pass)",
            ms(t.merge, t.frames)
        );
    }
    for (i, k) in p.sinks.iter().enumerate() {
        let _ = writeln!(
            s,
            "sink[{i}]: written {}, dropped {}, errors {}",
            k.written, k.dropped, k.errors
        );
    }
    s
}
