//! `twinfuse evaluate`: compares the roadside stage's output (`guarantee.jsonl`, `map.json`)
//! with the simulator's ground truth (`scenario.json`, `truth.jsonl`): probe position
//! residuals before and after registration, time-guarantee correctness and false guarantees.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use serde::Serialize;
use twinfuse::geo::{Geodetic, MapFrame};
use twinfuse::roadside::record::{GUARANTEE_FILE, GuaranteeRecord, MAP_INFO_FILE, MapInfo};
use twinfuse_sim::roadside::{FACTS_FILE, ProbeFrameTruth, ScenarioFacts, TRUTH_FILE};

#[derive(clap::Args, Debug)]
pub struct EvaluateArgs {
    /// The scenario directory (scenario.json, truth.jsonl).
    #[arg(long)]
    pub scenario: PathBuf,
    /// The roadside stage's output directory (guarantee.jsonl, map.json).
    #[arg(long)]
    pub output: PathBuf,
    /// Also write the figures as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// A position guarantee with a larger residual is a false guarantee, metres.
    #[arg(long, default_value_t = 0.06)]
    pub position_tolerance_m: f64,
}

/// min / mean / max (and median, 95th percentile) of a set of values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Spread {
    pub n: usize,
    pub min: f64,
    pub mean: f64,
    pub max: f64,
    pub p50: f64,
    pub p95: f64,
}

impl Spread {
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        // Nearest-rank percentiles.
        let rank = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Self {
            n: v.len(),
            min: v[0],
            mean: v.iter().sum::<f64>() / v.len() as f64,
            max: v[v.len() - 1],
            p50: rank(0.5),
            p95: rank(0.95),
        })
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Evaluation {
    pub scenario: String,
    pub feature_poor: bool,
    pub voxel_m: f64,
    pub frames_in_truth: usize,
    pub frames_evaluated: usize,
    /// Evaluated frames that came while the base map was still being built (the method's
    /// warm-up: nothing can be guaranteed then), and the time guarantees correct over the
    /// frames after it.
    pub warm_up_frames: usize,
    pub time_correct_rate_after_warm_up: f64,
    pub position_guarantee_rate_after_warm_up: f64,
    /// Records whose claimed stamp matched no truth frame.
    pub unmatched_records: usize,
    /// LiDAR position residuals (m): the initial alignment from the identification, and
    /// after G-ICP over the position-guaranteed frames.
    pub residual_identification_m: Option<Spread>,
    pub residual_registration_m: Option<Spread>,
    /// |estimated - true| time offset (ms) over the time-guaranteed frames, and over every
    /// frame that had an estimate.
    pub time_error_guaranteed_ms: Option<Spread>,
    pub time_error_all_ms: Option<Spread>,
    pub position_guaranteed: usize,
    pub time_guaranteed: usize,
    pub guaranteed: usize,
    /// Correct time guarantees (true offset within the estimate +- 3 sigma and error below
    /// half a frame period) over all evaluated frames, and over the time guarantees.
    pub time_correct: usize,
    pub time_correct_rate: f64,
    pub time_correct_of_guaranteed: f64,
    pub position_guarantee_rate: f64,
    pub time_guarantee_rate: f64,
    pub guarantee_rate: f64,
    /// Guarantees that are wrong: position residual above the tolerance, or a time
    /// guarantee that is not correct.
    pub false_position_guarantees: usize,
    pub false_time_guarantees: usize,
    pub false_guarantees: usize,
    pub false_guarantee_rate: f64,
    pub position_tolerance_m: f64,
    pub goals: Vec<Goal>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Goal {
    pub what: String,
    pub target: String,
    pub value: Option<f64>,
    pub met: bool,
}

fn rate(n: usize, d: usize) -> f64 {
    if d == 0 { 0.0 } else { n as f64 / d as f64 }
}

fn distance(a: &[f64; 3], b: &Vector3<f64>) -> f64 {
    (Vector3::from(*a) - b).norm()
}

/// The figures from already-read files.
pub fn evaluate(
    facts: &ScenarioFacts,
    truth: &[ProbeFrameTruth],
    records: &[GuaranteeRecord],
    map: &MapInfo,
    frame: &MapFrame,
    position_tolerance_m: f64,
) -> Result<Evaluation> {
    let period = facts.frame_period_ns;
    let mut e = Evaluation {
        scenario: facts.name.clone(),
        feature_poor: facts.feature_poor,
        voxel_m: map.voxel_m,
        frames_in_truth: truth.len(),
        position_tolerance_m,
        ..Evaluation::default()
    };
    let (mut before, mut after, mut t_guar, mut t_all) = (vec![], vec![], vec![], vec![]);
    for r in records {
        // Matched by the claimed stamp: the frame start both sides state.
        let Some(t) = truth
            .iter()
            .min_by_key(|t| (t.t_stamped_tai_ns - r.claimed_stamp_tai_ns).abs())
            .filter(|t| (t.t_stamped_tai_ns - r.claimed_stamp_tai_ns).abs() * 2 < period)
        else {
            e.unmatched_records += 1;
            continue;
        };
        e.frames_evaluated += 1;
        if r.reason
            .as_deref()
            .is_some_and(|w| w.starts_with("base map:"))
        {
            e.warm_up_frames += 1;
        }
        let g = t.lidar_position;
        let truth_map = frame
            .to_map(Geodetic::new(g.lat_deg, g.lon_deg, g.h_m))
            .with_context(|| format!("truth frame {}: position outside the map frame", t.seq))?;
        if let Some(p) = &r.initial_lidar_position_m {
            before.push(distance(p, &truth_map));
        }
        let mut position_false = false;
        if r.position_guaranteed {
            e.position_guaranteed += 1;
            if let Some(p) = &r.lidar_position_m {
                let d = distance(p, &truth_map);
                after.push(d);
                position_false = d > position_tolerance_m;
            }
        }
        let true_offset = t.t_true_tai_ns - t.t_stamped_tai_ns;
        let mut time_false = false;
        if let Some(est) = r.time_offset_ns {
            let err = (est - true_offset).abs();
            t_all.push(err as f64 * 1e-6);
            if r.time_guaranteed {
                e.time_guaranteed += 1;
                t_guar.push(err as f64 * 1e-6);
                let within_sigma = r
                    .time_sigma_ns
                    .is_some_and(|s| err as f64 <= 3.0 * s as f64);
                let correct = within_sigma && err * 2 < period;
                e.time_correct += usize::from(correct);
                time_false = !correct;
            }
        }
        if r.guaranteed {
            e.guaranteed += 1;
        }
        e.false_position_guarantees += usize::from(position_false);
        e.false_time_guarantees += usize::from(time_false);
        e.false_guarantees += usize::from(r.guaranteed && (position_false || time_false));
    }
    let n = e.frames_evaluated;
    e.residual_identification_m = Spread::of(&before);
    e.residual_registration_m = Spread::of(&after);
    e.time_error_guaranteed_ms = Spread::of(&t_guar);
    e.time_error_all_ms = Spread::of(&t_all);
    e.time_correct_rate = rate(e.time_correct, n);
    let after = n.saturating_sub(e.warm_up_frames);
    e.time_correct_rate_after_warm_up = rate(e.time_correct, after);
    e.position_guarantee_rate_after_warm_up = rate(e.position_guaranteed, after);
    e.time_correct_of_guaranteed = rate(e.time_correct, e.time_guaranteed);
    e.position_guarantee_rate = rate(e.position_guaranteed, n);
    e.time_guarantee_rate = rate(e.time_guaranteed, n);
    e.guarantee_rate = rate(e.guaranteed, n);
    e.false_guarantee_rate = rate(e.false_guarantees, n);
    e.goals = goals(&e);
    Ok(e)
}

/// Issue 7's goals for this run's variant and voxel size.
fn goals(e: &Evaluation) -> Vec<Goal> {
    let mut g = Vec::new();
    let mut push = |what: &str, target: String, value: Option<f64>, met: bool| {
        g.push(Goal {
            what: what.into(),
            target,
            value,
            met,
        });
    };
    if e.feature_poor {
        let v = e.false_guarantees as f64;
        push(
            "false guarantees (feature-poor)",
            "0".into(),
            Some(v),
            v == 0.0,
        );
        return g;
    }
    let mean = e.residual_registration_m.map(|s| s.mean);
    let max = e.residual_registration_m.map(|s| s.max);
    push(
        "mean residual after registration (m)",
        "<= 0.03".into(),
        mean,
        mean.is_some_and(|v| v <= 0.03),
    );
    push(
        "max residual after registration (m)",
        "<= 0.06".into(),
        max,
        max.is_some_and(|v| v <= 0.06),
    );
    let need = if e.voxel_m <= 0.03 {
        0.98
    } else if e.voxel_m <= 0.07 {
        0.97
    } else {
        0.95
    };
    push(
        "correct time guarantees (of all frames)",
        format!(">= {need}"),
        Some(e.time_correct_rate),
        e.time_correct_rate >= need,
    );
    g
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    serde_json::from_str(&text).with_context(|| path.display().to_string())
}

fn read_lines<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).with_context(|| format!("{} line {}", path.display(), i + 1))
        })
        .collect()
}

#[derive(serde::Deserialize)]
struct MapFile {
    map: MapInfo,
}

pub fn cmd_evaluate(args: &EvaluateArgs) -> Result<()> {
    let facts: ScenarioFacts = read_json(&args.scenario.join(FACTS_FILE))?;
    let truth: Vec<ProbeFrameTruth> = read_lines(&args.scenario.join(TRUTH_FILE))?;
    let map_path = args.output.join(MAP_INFO_FILE);
    let map = read_json::<MapFile>(&map_path)?.map;
    let frame = map
        .map_frame()
        .map_err(|e| anyhow::anyhow!("{}: {e}", map_path.display()))?;
    let records: Vec<GuaranteeRecord> = read_lines(&args.output.join(GUARANTEE_FILE))?;
    if records.is_empty() {
        bail!("{}: no records", args.output.join(GUARANTEE_FILE).display());
    }
    let e = evaluate(
        &facts,
        &truth,
        &records,
        &map,
        &frame,
        args.position_tolerance_m,
    )?;
    print!("{}", text(&e));
    if let Some(path) = &args.json {
        let json = serde_json::to_string_pretty(&e)? + "\n";
        std::fs::write(path, json).with_context(|| path.display().to_string())?;
    }
    Ok(())
}

fn spread_line(name: &str, s: &Option<Spread>, scale: f64, unit: &str) -> String {
    match s {
        Some(s) => format!(
            "{name}: min {:.2} / mean {:.2} / max {:.2} {unit} (median {:.2}, p95 {:.2}, n {})\n",
            s.min * scale,
            s.mean * scale,
            s.max * scale,
            s.p50 * scale,
            s.p95 * scale,
            s.n
        ),
        None => format!("{name}: none\n"),
    }
}

pub fn text(e: &Evaluation) -> String {
    let pct = |v: f64| v * 100.0;
    let mut s = format!(
        "scenario {} (feature-poor: {}), voxel {} m: {} of {} truth frames evaluated, {} records unmatched\n",
        e.scenario,
        e.feature_poor,
        e.voxel_m,
        e.frames_evaluated,
        e.frames_in_truth,
        e.unmatched_records
    );
    s += &spread_line(
        "position residual, identification",
        &e.residual_identification_m,
        100.0,
        "cm",
    );
    s += &spread_line(
        "position residual, after G-ICP",
        &e.residual_registration_m,
        100.0,
        "cm",
    );
    s += &spread_line(
        "time error, guaranteed frames",
        &e.time_error_guaranteed_ms,
        1.0,
        "ms",
    );
    s += &spread_line("time error, all estimates", &e.time_error_all_ms, 1.0, "ms");
    s += &format!(
        "guarantee rates: position {:.1} %, time {:.1} %, both {:.1} %\n",
        pct(e.position_guarantee_rate),
        pct(e.time_guarantee_rate),
        pct(e.guarantee_rate)
    );
    s += &format!(
        "time guarantees correct: {:.1} % of frames, {:.1} % of time guarantees\n",
        pct(e.time_correct_rate),
        pct(e.time_correct_of_guaranteed)
    );
    s += &format!(
        "after the base map's warm-up ({} frames): position guaranteed {:.1} %, time \
         guarantees correct {:.1} % of frames\n",
        e.warm_up_frames,
        pct(e.position_guarantee_rate_after_warm_up),
        pct(e.time_correct_rate_after_warm_up)
    );
    s += &format!(
        "false guarantees: {} ({:.1} %): position {} (tolerance {} m), time {}\n",
        e.false_guarantees,
        pct(e.false_guarantee_rate),
        e.false_position_guarantees,
        e.position_tolerance_m,
        e.false_time_guarantees
    );
    for g in &e.goals {
        s += &format!(
            "goal {}: {} {} -> {}\n",
            g.what,
            g.target,
            g.value.map_or("none".into(), |v| format!("{v:.4}")),
            if g.met { "met" } else { "NOT met" }
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinfuse::geo::LocalEnu;
    use twinfuse_sim::roadside::{FixedFacts, GeodeticDeg, LivoxFacts, Pose, ProbeFacts};

    const ORIGIN: Geodetic = Geodetic::new(35.68, 139.76, 40.0);
    const PERIOD: i64 = 100_000_000;

    fn pose() -> Pose {
        Pose {
            position_m: [0.0; 3],
            rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
        }
    }

    fn livox() -> LivoxFacts {
        LivoxFacts {
            model: "avia".into(),
            broadcast_code: "0".into(),
            device_ip: "127.0.0.1".into(),
            host_data_port: 0,
            capture: "c.pcap".into(),
        }
    }

    fn facts(feature_poor: bool) -> ScenarioFacts {
        let g = GeodeticDeg {
            lat_deg: ORIGIN.lat_deg,
            lon_deg: ORIGIN.lon_deg,
            h_m: ORIGIN.h_m,
        };
        ScenarioFacts {
            name: "roadside".into(),
            seed: 1,
            feature_poor,
            start_tai_ns: 0,
            duration_s: 1.0,
            frame_period_ns: PERIOD,
            world_origin: g,
            jprcs_zone: 9,
            fixed: FixedFacts {
                lidar: livox(),
                position: g,
                heading_deg: 0.0,
                pitch_deg: 0.0,
                roll_deg: 0.0,
                pose_world: pose(),
            },
            probe: ProbeFacts {
                lidar: livox(),
                lidar_to_vehicle: pose(),
                antenna_in_vehicle_m: [0.0, 0.0, 0.29],
                gnss_log: "g.ubx".into(),
                ahrs_log: "a.mtb".into(),
                ahrs_to_vehicle: pose(),
                clock_offset_ns: 30_000_000,
                vehicle_size_m: [4.4, 1.8, 1.5],
            },
        }
    }

    /// A truth frame whose LiDAR is at ENU `enu` of the origin.
    fn truth(seq: u64, enu: [f64; 3], enu_frame: &LocalEnu) -> ProbeFrameTruth {
        let g = enu_frame.inverse(Vector3::from(enu)).unwrap();
        ProbeFrameTruth {
            seq,
            t_true_tai_ns: seq as i64 * PERIOD - 30_000_000,
            t_stamped_tai_ns: seq as i64 * PERIOD,
            lidar_world: pose(),
            lidar_position: GeodeticDeg {
                lat_deg: g.lat_deg,
                lon_deg: g.lon_deg,
                h_m: g.h_m,
            },
            vehicle_world: pose(),
            speed_mps: 1.0,
            static_points: 0,
            dynamic_points: 0,
        }
    }

    fn record(
        seq: u64,
        before: [f64; 3],
        after: [f64; 3],
        offset_ms: f64,
        sigma_ms: f64,
    ) -> GuaranteeRecord {
        GuaranteeRecord {
            seq,
            claimed_stamp_tai_ns: seq as i64 * PERIOD + 1_000,
            initial_lidar_position_m: Some(before),
            lidar_position_m: Some(after),
            position_guaranteed: true,
            time_offset_ns: Some((offset_ms * 1e6) as i64),
            time_sigma_ns: Some((sigma_ms * 1e6) as i64),
            time_guaranteed: true,
            guaranteed: true,
            ..GuaranteeRecord::default()
        }
    }

    #[test]
    fn residuals_rates_and_false_guarantees_by_hand() {
        let enu = LocalEnu::new(ORIGIN).unwrap();
        let frame = MapFrame::Enu(enu.clone());
        let map = MapInfo::new(&frame, [0.0; 3], 0.05, PERIOD);
        let truths: Vec<_> = (0..4)
            .map(|i| truth(i, [i as f64, 2.0, 0.5], &enu))
            .collect();
        let p = |i: u64, dx: f64| [i as f64 + dx, 2.0, 0.5];
        let mut recs = vec![
            // 2 cm and 4 cm after, 50 / 80 cm before; time -30 ms exactly and 5 ms off.
            record(0, p(0, 0.5), p(0, 0.02), -30.0, 2.0),
            record(1, p(1, 0.8), p(1, 0.04), -25.0, 2.0), // 5 ms > 3 x 1.67? no: 3 x 2 = 6 ms
            // Position 10 cm off: a false position guarantee; time 20 ms off with 10 ms
            // sigma: within 3 sigma, below half a period: correct.
            record(2, p(2, 0.3), p(2, 0.10), -10.0, 10.0),
            // Time 60 ms off: above half a period, so wrong although within 3 sigma.
            record(3, p(3, 0.2), p(3, 0.01), 30.0, 30.0),
        ];
        recs[1].time_sigma_ns = Some(1_000_000); // 5 ms > 3 x 1 ms: not correct
        // A record with no truth frame near its stamp.
        let mut stray = record(9, p(0, 0.0), p(0, 0.0), 0.0, 1.0);
        stray.claimed_stamp_tai_ns = 9 * PERIOD;
        recs.push(stray);
        let e = evaluate(&facts(false), &truths, &recs, &map, &frame, 0.06).unwrap();
        assert_eq!((e.frames_evaluated, e.unmatched_records), (4, 1));
        let after = e.residual_registration_m.unwrap();
        assert!((after.min - 0.01).abs() < 1e-6 && (after.max - 0.10).abs() < 1e-6);
        assert!((after.mean - (0.02 + 0.04 + 0.10 + 0.01) / 4.0).abs() < 1e-6);
        let before = e.residual_identification_m.unwrap();
        assert!((before.mean - (0.5 + 0.8 + 0.3 + 0.2) / 4.0).abs() < 1e-6);
        assert_eq!(e.time_correct, 2);
        assert!((e.time_correct_rate - 0.5).abs() < 1e-12);
        assert_eq!(
            (e.false_position_guarantees, e.false_time_guarantees),
            (1, 2)
        );
        // Frames 1, 2 and 3 are wrong in some way.
        assert_eq!(e.false_guarantees, 3);
        let terr = e.time_error_guaranteed_ms.unwrap();
        assert!((terr.max - 60.0).abs() < 1e-6 && terr.min.abs() < 1e-6);
        assert!(e.goals.iter().all(|g| !g.met), "{:?}", e.goals);
        assert!(text(&e).contains("NOT met"));
    }

    #[test]
    fn feature_poor_goal_is_no_false_guarantee() {
        let enu = LocalEnu::new(ORIGIN).unwrap();
        let frame = MapFrame::Enu(enu.clone());
        let map = MapInfo::new(&frame, [0.0; 3], 0.1, PERIOD);
        let truths = vec![truth(0, [0.0, 0.0, 0.0], &enu)];
        let mut r = record(0, [1.0, 0.0, 0.0], [0.5, 0.0, 0.0], 0.0, 1.0);
        r.position_guaranteed = false;
        r.time_guaranteed = false;
        r.guaranteed = false;
        let e = evaluate(&facts(true), &truths, &[r], &map, &frame, 0.06).unwrap();
        assert_eq!(e.false_guarantees, 0);
        assert_eq!(e.guarantee_rate, 0.0);
        assert_eq!(e.goals.len(), 1);
        assert!(e.goals[0].met);
        assert!(e.residual_registration_m.is_none());
    }

    #[test]
    fn spread_percentiles() {
        let s = Spread::of(&[3.0, 1.0, 2.0, 4.0]).unwrap();
        assert_eq!(
            (s.min, s.max, s.mean, s.p50, s.p95),
            (1.0, 4.0, 2.5, 2.0, 4.0)
        );
        assert!(Spread::of(&[]).is_none());
    }
}
