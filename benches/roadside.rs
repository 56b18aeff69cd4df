//! The roadside guarantee stage per step and as a whole tick, on the synthetic street with
//! about 24 000 fixed + 24 000 mobile points per frame (100 ms of two 240 000 points/s
//! Livox), beside a memcpy of the same points; in wall time (what the loop waits for: the
//! heavy steps run on rayon's pool, on both cores) and in the process's CPU time.

// The daemon's allocator, so the figures are the daemon's (src/alloc.rs).
#[global_allocator]
static ALLOCATOR: twinfuse::alloc::LineAligned = twinfuse::alloc::LineAligned;

use std::hint::black_box;

use criterion::measurement::Measurement;
use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Isometry3;
use twinfuse::batch::PointBatch;
use twinfuse::config::{Config, RoadsideConfig};
use twinfuse::map4d::Map4d;
use twinfuse::nav::NavRecord;
use twinfuse::roadside::buffers::{FixedFrames, transform_into};
use twinfuse::roadside::preprocess::{self, BaseMapState, FixedPreprocessor, level_mobile};
use twinfuse::roadside::synthetic::RoadsideScene;
use twinfuse::roadside::{RoadsideStage, identify, integrate, register, timeguard};
use twinfuse::time::{Stamp, Timestamp};
use twinfuse_spatial::synthetic::{self, Rng};
use twinfuse_spatial::{BaseMap, IndexedCloud, Point, VoxelGrid};

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::ProcessCpuTime;

const POINTS: usize = 24_000;
/// Frames generated; the bench of the whole tick cycles through them.
const FRAMES: u64 = 30;

const CONFIG: &str = r#"
[[sensor]]
name = "avia"
kind = "livox"
livox = { model = "avia" }
[[sensor]]
name = "horizon"
kind = "livox"
livox = { model = "horizon" }
[[serial]]
name = "gnss"
kind = "ublox"
path = "/dev/null"
baud = 115200
[[serial]]
name = "ahrs"
kind = "xsens"
path = "/dev/null"
baud = 115200
[roadside]
fixed = "avia"
probe = "horizon"
gnss = "gnss"
ahrs = "ahrs"
fixed_pose = { lat_deg = 35.68, lon_deg = 139.76, h_m = 43.0, heading_deg = 80.0 }
map_frame = { jprcs_zone = 9 }
voxel_m = 0.05
base_map = { pcd = "unused.pcd" }
vehicle_size_m = [4.4, 1.8, 1.5]
body_centre_in_vehicle_m = [0.0, 0.0, 0.75]
time_k = 3
output = "out"
"#;

fn roadside() -> RoadsideConfig {
    let cfg = Config::parse(CONFIG, "bench.toml".as_ref(), "/".as_ref()).expect("config");
    cfg.roadside.expect("roadside")
}

struct Setup {
    r: RoadsideConfig,
    scene: RoadsideScene,
    base: Vec<Point>,
    fixed: Vec<PointBatch>,
    mobile: Vec<PointBatch>,
    /// The nav records of the frames' span (the tick bench re-stamps them per cycle).
    nav: Vec<NavRecord>,
}

fn setup() -> Setup {
    let r = roadside();
    let probe =
        RoadsideStage::new(&r, 0, 1, Isometry3::identity(), 100_000_000, None).expect("stage");
    let mut scene = RoadsideScene::street(probe.settings().map_t_fixed);
    // Densities for 24 000 points per frame over the street's surface.
    let area = synthetic::sample(&scene.static_scene, 1.0, 0.0, &mut Rng::new(1)).len() as f64;
    scene.fixed_density = POINTS as f64 / area;
    scene.mobile_density = POINTS as f64 / area;
    let mut grid = VoxelGrid::new(r.voxel_m as f32).expect("voxel");
    let mut base = Vec::new();
    grid.downsample(&scene.base_map_points(1), &mut base);
    let fixed = (0..FRAMES).map(|i| scene.fixed_batch(i)).collect();
    let mobile = (0..FRAMES).map(|i| scene.mobile_batch(i)).collect();
    let span = scene.period_ns * FRAMES as i64;
    let nav = scene.nav_records(
        &probe.settings().site,
        scene.stamp(0),
        scene.stamp(0) + span,
        0.6,
    );
    Setup {
        r,
        scene,
        base,
        fixed,
        mobile,
        nav,
    }
}

fn stage(s: &Setup) -> RoadsideStage {
    RoadsideStage::new(
        &s.r,
        0,
        1,
        s.scene.vehicle_t_lidar,
        s.scene.period_ns,
        Some(BaseMap::from_points(s.base.clone())),
    )
    .expect("stage")
}

/// The nav records of the generated frames' span, re-stamped to cycle `cycle` like the
/// frames (`restamped`): each cycle drives the same stretch of street again, so every cycle's
/// frames are identified and registered, not only the first's.
fn push_nav_cycle(st: &mut RoadsideStage, s: &Setup, cycle: u64) {
    let shift = cycle as i64 * s.scene.period_ns * FRAMES as i64;
    for rec in &s.nav {
        let mut rec = rec.clone();
        let t = Timestamp::from_ns(rec.stamp.t.ns() + shift);
        rec.stamp = Stamp::new(t, rec.stamp.sigma_ns, rec.stamp.source);
        st.push_nav(&rec);
    }
}

fn copy_xyz(src: &PointBatch, dst: &mut PointBatch) {
    dst.x.copy_from_slice(&src.x);
    dst.y.copy_from_slice(&src.y);
    dst.z.copy_from_slice(&src.z);
}

/// Frame `i` of a cycling sequence: the generated frame `i % FRAMES`, re-stamped so stamps
/// keep increasing (the movers jump back at each cycle; the work per frame is the same).
fn restamped(b: &PointBatch, cycle: u64, period_ns: i64) -> PointBatch {
    let mut b = b.clone();
    let t = b.stamp.t.ns() + (cycle * FRAMES) as i64 * period_ns;
    b.stamp = Stamp::new(Timestamp::from_ns(t), b.stamp.sigma_ns, b.stamp.source);
    b.seq += cycle * FRAMES;
    b
}

fn bench<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let s = setup();
    let mut st = stage(&s);
    push_nav_cycle(&mut st, &s, 0);
    push_nav_cycle(&mut st, &s, 1);
    let settings = st.settings().clone();
    let k = settings.time_k;
    let (f0, m0) = (&s.fixed[10], &s.mobile[10]);
    eprintln!(
        "fixed frame {} points, mobile frame {} points, base map {} points",
        f0.len(),
        m0.len(),
        s.base.len()
    );
    let map = BaseMapState::from_map(BaseMap::from_points(s.base.clone()), &settings);
    let ready = map.ready().expect("base map");
    let mut pre = FixedPreprocessor::new(settings.voxel_m).expect("voxel");
    let mut frames = FixedFrames::default();
    for i in 10 - k as usize..=10 + k as usize {
        frames.push(pre.process(&s.fixed[i], &settings, Some(&ready.map)));
    }
    let stamp = m0.stamp.t;
    let fixed0 = frames.at(stamp).expect("fixed frame at the stamp");
    let dynamic0 = fixed0.dynamic_points();
    let q = s.scene.vehicle_pose(s.scene.true_time(10)).rotation;
    let lev = level_mobile(m0, &q, preprocess::Motion::default(), &settings);
    let hint = settings
        .site
        .geodetic(&(s.scene.vehicle_pose(stamp.ns()).translation.vector))
        .expect("hint");
    let init =
        identify::identify_and_align(&dynamic0, hint, lev.enu_yaw, &settings).expect("identified");
    let moving = IndexedCloud::new(dynamic0.clone());
    let mut cleaned = Vec::new();
    identify::clean(
        &lev.points,
        &init.map_t_levelled,
        &moving,
        &ready.map,
        &settings,
        &mut cleaned,
    );
    let reg =
        register::register(&cleaned, &lev.level, &init, ready, &settings).expect("registered");
    eprintln!(
        "registration: {:?}, {} iterations, inliers {:.2} of {} source points",
        reg.reg.verdict, reg.reg.iterations, reg.reg.inlier_ratio, reg.reg.source_points
    );
    let mut in_map = Vec::new();
    transform_into(&reg.map_t_levelled, &lev.points, &mut in_map);
    let mut grid = VoxelGrid::new(settings.voxel_m).expect("voxel");
    let mut mobile_ds = Vec::new();
    grid.downsample(&in_map, &mut mobile_ds);

    let mut g = c.benchmark_group(group);
    g.sample_size(10);
    g.throughput(Throughput::Elements((f0.len() + m0.len()) as u64));
    let mut dst_f = f0.clone();
    let mut dst_m = m0.clone();
    g.bench_function("memcpy_points", |b| {
        b.iter(|| {
            copy_xyz(black_box(f0), &mut dst_f);
            copy_xyz(black_box(m0), &mut dst_m);
        })
    });
    g.bench_function("preprocess_fixed", |b| {
        b.iter(|| pre.process(black_box(f0), &settings, Some(&ready.map)))
    });
    g.bench_function("preprocess_mobile", |b| {
        b.iter(|| level_mobile(black_box(m0), &q, preprocess::Motion::default(), &settings))
    });
    g.bench_function("identify", |b| {
        b.iter(|| identify::identify_and_align(black_box(&dynamic0), hint, lev.enu_yaw, &settings))
    });
    g.bench_function("align_clean", |b| {
        let mut out = Vec::new();
        b.iter(|| {
            let moving = IndexedCloud::new(dynamic0.clone());
            identify::clean(
                black_box(&lev.points),
                &init.map_t_levelled,
                &moving,
                &ready.map,
                &settings,
                &mut out,
            )
        })
    });
    g.bench_function("register_source_prep", |b| {
        b.iter(|| twinfuse_spatial::GicpCloud::new(black_box(&cleaned), &settings.source_prep))
    });
    g.bench_function("register", |b| {
        b.iter(|| register::register(black_box(&cleaned), &lev.level, &init, ready, &settings))
    });
    g.bench_function("time_guarantee", |b| {
        b.iter(|| {
            let map_t_vehicle = reg.map_t_lidar * settings.vehicle_t_lidar.inverse();
            let body = timeguard::body_box(
                &map_t_vehicle,
                &settings.body_centre,
                settings.vehicle_size_m,
            );
            let window = timeguard::TimeWindow::new(stamp, s.scene.period_ns, k, &frames, None);
            let near = window.near_moving(
                &mobile_ds,
                settings.time.max_distance,
                &body,
                settings.time.body_gate,
            );
            window.guarantee(&near, body, &settings.time, settings.time_sigma_floor_ns)
        })
    });
    g.bench_function("integrate", |b| {
        b.iter_batched_ref(
            || Map4d::new(settings.map).expect("map"),
            |m| {
                integrate::integrate(
                    m,
                    &ready.map,
                    &mobile_ds,
                    &settings.site.origin,
                    settings.dynamic_radius_m,
                    stamp,
                )
            },
            BatchSize::SmallInput,
        )
    });
    // The whole tick: one fixed frame in, one mobile frame guaranteed.
    let mut i = 0u64;
    let p = s.scene.period_ns;
    let warm = u64::from(k) + 1;
    for j in 0..warm {
        st.push_batch(s.fixed[j as usize].clone());
    }
    let mut guaranteed = 0u64;
    let mut ticks = 0u64;
    let mut weak_tilts = 0u64;
    g.bench_function("whole_tick", |b| {
        b.iter_batched(
            || {
                let n = i + warm;
                // One cycle ahead, so the last frames' motion and nav waits are covered (a
                // few hundred records once per cycle, inside the measured routine).
                let nav = (i > 0 && i.is_multiple_of(FRAMES)).then_some(i / FRAMES + 1);
                let f = restamped(&s.fixed[(n % FRAMES) as usize], n / FRAMES, p);
                let m = restamped(&s.mobile[(i % FRAMES) as usize], i / FRAMES, p);
                i += 1;
                (f, m, nav)
            },
            |(f, m, nav)| {
                if let Some(cycle) = nav {
                    push_nav_cycle(&mut st, &s, cycle);
                }
                let now = f.stamp.t;
                st.push_batch(f);
                st.push_batch(m);
                st.poll(now, |r| {
                    ticks += 1;
                    guaranteed += u64::from(r.guaranteed);
                    weak_tilts += u64::from(r.weak_tilt_accepted.is_some());
                });
            },
            BatchSize::PerIteration,
        )
    });
    eprintln!(
        "whole tick: {guaranteed} of {ticks} mobile frames guaranteed ({weak_tilts} with a weak \
         tilt judged at the held height)"
    );
    g.finish();
}

fn wall(c: &mut Criterion) {
    bench(c, "roadside");
}

fn cpu(c: &mut Criterion<ProcessCpuTime>) {
    bench(c, "roadside_cpu");
}

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ProcessCpuTime);
    targets = cpu
}
criterion_main!(wall_time, cpu_time);
