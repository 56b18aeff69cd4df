//! `[roadside]`: the spatiotemporal guarantee of issue 7. A fixed, surveyed Livox vouches for
//! a probe vehicle's Livox (position by G-ICP, time by the RMSE curve); this section names the
//! four devices, the fixed scanner's pose, the map frame and every threshold of the stages.

use std::path::PathBuf;

use serde::Deserialize;

use super::{Config, SensorKind};

type Fault = (String, String);

/// The fixed scanner's pose as surveyed: JGD2011 position of the LiDAR origin (ellipsoidal
/// height) and its heading (clockwise from true north), pitch and roll.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FixedPose {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub h_m: f64,
    pub heading_deg: f64,
    #[serde(default)]
    pub pitch_deg: f64,
    #[serde(default)]
    pub roll_deg: f64,
}

/// The map frame: a JPRCS zone or a local ENU plane at a surveyed origin.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, untagged)]
pub enum MapFrameConfig {
    Jprcs { jprcs_zone: u8 },
    Enu { enu_origin: [f64; 3] },
}

/// Where the base map comes from.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, untagged)]
pub enum BaseMapSource {
    /// Built from the fixed scanner's first `seconds`.
    Seconds { seconds: f64 },
    /// Loaded from a PCD (x, y, z in the map frame minus the site origin).
    Pcd { pcd: PathBuf },
}

/// G-ICP of the mobile cloud against the base map.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GicpConfig {
    /// Voxel leaf of the mobile cloud before G-ICP, metres.
    #[serde(default = "default_gicp_voxel")]
    pub voxel_m: f32,
    /// Neighbours per covariance.
    #[serde(default = "default_gicp_k")]
    pub k: usize,
    #[serde(default = "default_gicp_corr")]
    pub max_correspondence_m: f64,
    #[serde(default = "default_gicp_iter")]
    pub max_iterations: usize,
    #[serde(default = "default_inlier")]
    pub min_inlier_ratio: f64,
    #[serde(default = "default_eig")]
    pub min_relative_eigenvalue: f64,
    /// Fewer mobile points than this (after the G-ICP leaf) inside the fixed scanner's view
    /// are no registration to guarantee a position with, however well they fit: the
    /// degeneracy check measures directions against each other, not against the noise.
    #[serde(default = "default_min_source_points")]
    pub min_source_points: usize,
    /// A roll or pitch weaker than `min_relative_eigenvalue` but at least this leaves the
    /// position guaranteed once the height is held from the fixed view (roof or floor) and
    /// the other directions pass: about the held reference the tilt moves the LiDAR only by
    /// its mounting height, and the stated sigma carries that. Set it to
    /// `min_relative_eigenvalue` to refuse every weak tilt.
    #[serde(default = "default_weak_tilt_eig")]
    pub weak_tilt_min_relative_eigenvalue: f64,
    /// Mobile points with no base-map point this close after the initial alignment lie
    /// outside what the fixed scanner saw and are not registered; 0 registers all.
    #[serde(default = "default_coverage")]
    pub coverage_m: f32,
    /// A registration that moves the vehicle farther than this (horizontally) from where
    /// the fixed scanner saw its body is no position guarantee: identification is good to
    /// a decimetre or two, and the clock error moves the body at most the speed times
    /// `mobile_clock_sigma_ms` along the track.
    #[serde(default = "default_max_shift")]
    pub max_shift_m: f64,
    /// A registration whose stated position sigma (its largest axis, held directions
    /// included) exceeds this is no position guarantee: two sigmas must stay within the
    /// 6 cm the guarantee is for.
    #[serde(default = "default_max_position_sigma")]
    pub max_position_sigma_m: f64,
    /// Added in quadrature to each axis of the stated position sigma. Why: the Hessian's
    /// covariance takes every point's error as independent, but the map's and the scanners'
    /// errors are shared by many points, so alone it understates the error (on the
    /// scenario, 135 of 398 guaranteed positions lay beyond three of its sigmas; with 1 cm
    /// added, 1).
    #[serde(default = "default_position_sigma_floor")]
    pub position_sigma_floor_m: f64,
    /// Added in quadrature to each axis of the stated rotation sigma (degrees), for the
    /// same reason: on the scenario the Hessian's tilt sigma alone was exceeded 2.3 times
    /// by the median frame; with 0.1 deg added, 1 of 534 guaranteed frames lay beyond three.
    #[serde(default = "default_rotation_sigma_floor")]
    pub rotation_sigma_floor_deg: f64,
    /// Add points to the base map's target on the planes between neighbours where it is
    /// sampled sparser than `voxel_m` (docs/ROADSIDE.md, step 6). On by default: on the
    /// scenario it gave more guarantees at every voxel size and no false one.
    #[serde(default = "default_true")]
    pub interpolate_target: bool,
}

impl Default for GicpConfig {
    fn default() -> Self {
        Self {
            voxel_m: default_gicp_voxel(),
            k: default_gicp_k(),
            max_correspondence_m: default_gicp_corr(),
            max_iterations: default_gicp_iter(),
            min_inlier_ratio: default_inlier(),
            min_relative_eigenvalue: default_eig(),
            weak_tilt_min_relative_eigenvalue: default_weak_tilt_eig(),
            min_source_points: default_min_source_points(),
            coverage_m: default_coverage(),
            max_shift_m: default_max_shift(),
            max_position_sigma_m: default_max_position_sigma(),
            position_sigma_floor_m: default_position_sigma_floor(),
            rotation_sigma_floor_deg: default_rotation_sigma_floor(),
            interpolate_target: true,
        }
    }
}

fn default_gicp_voxel() -> f32 {
    // Garden furniture is decimetres across: at 0.2 m leaves a pot or a trunk is one or two
    // points and the registration leans on floor and walls alone (tilting by tenths of a
    // degree on the scenario); 0.1 m keeps their shape.
    0.1
}
fn default_true() -> bool {
    true
}
fn default_gicp_k() -> usize {
    20
}
fn default_gicp_corr() -> f64 {
    1.5
}
fn default_gicp_iter() -> usize {
    30
}
fn default_max_shift() -> f64 {
    0.5
}
fn default_max_position_sigma() -> f64 {
    0.03
}
fn default_position_sigma_floor() -> f64 {
    0.01
}
fn default_rotation_sigma_floor() -> f64 {
    0.1
}
fn default_coverage() -> f32 {
    0.3
}
fn default_weak_tilt_eig() -> f64 {
    // A tenth of the general threshold: a guard against a tilt the cost does not constrain
    // at all (the solver then follows noise), not a tuned value. On the scenario's weak
    // tilts (0.005-0.02) the held-height position was at most 2.5 cm off.
    0.002
}
fn default_min_source_points() -> usize {
    // On the scenario's laps every position within 6 cm rested on 2 000 points or more;
    // three frames the fixed scanner saw only the edge of rested on 97-131, 7-13 cm off.
    500
}
fn default_inlier() -> f64 {
    twinfuse_spatial::Gicp::default().min_inlier_ratio
}
fn default_eig() -> f64 {
    twinfuse_spatial::Gicp::default().min_relative_eigenvalue
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RoadsideConfig {
    /// Livox sensor names of the fixed roadside scanner and the probe's scanner.
    pub fixed: String,
    pub probe: String,
    /// Serial device names of the probe's GNSS receiver (lever arm applied by nav) and AHRS.
    pub gnss: String,
    pub ahrs: String,
    pub fixed_pose: FixedPose,
    pub map_frame: MapFrameConfig,
    /// Subtracted from map coordinates inside the stage so f32 clouds keep millimetres;
    /// default the fixed scanner's position.
    #[serde(default)]
    pub site_origin: Option<[f64; 3]>,
    /// Voxel leaf of the fixed frames, the base map and the 4D map (0.02, 0.05, 0.10).
    #[serde(default = "default_voxel")]
    pub voxel_m: f64,
    pub base_map: BaseMapSource,
    /// Base-map voxels must be seen from first to last sighting over this share of its frames
    /// (passers-by and the probe, filling a voxel only briefly, are not).
    #[serde(default = "default_min_fraction")]
    pub base_map_min_fraction: f32,
    /// A fixed point with no base-map point this close is dynamic.
    #[serde(default = "default_dynamic_radius")]
    pub dynamic_radius_m: f32,
    /// Dynamic points less than this above the base map's ground are newly seen ground (floor
    /// a vehicle shadowed while the map was built), not objects; 0 keeps them.
    #[serde(default = "default_ground_clearance")]
    pub ground_clearance_m: f32,
    /// Mobile points farther than this from the probe's LiDAR are removed.
    #[serde(default = "default_max_range")]
    pub max_range_m: f32,
    /// Euclidean clustering tolerance and smallest cluster.
    #[serde(default = "default_cluster_tol")]
    pub cluster_tolerance_m: f32,
    #[serde(default = "default_cluster_min")]
    pub cluster_min_points: usize,
    /// Clusters within this horizontal distance of the GNSS hint are candidates.
    #[serde(default = "default_gate")]
    pub identify_gate_m: f32,
    /// The probe vehicle's outer size (length, width, height).
    pub vehicle_size_m: [f32; 3],
    /// A cluster fits when each extent lies in [min_fraction x size, size + margin]: the
    /// fixed scanner sees only the sides facing it.
    #[serde(default = "default_size_min_fraction")]
    pub vehicle_size_min_fraction: f32,
    #[serde(default = "default_size_margin")]
    pub vehicle_size_margin_m: f32,
    /// How well the fixed scanner places the body across its track from the faces it sees
    /// (one sigma, metres). When set, a registration the scene leaves open across the track
    /// (walls along it) holds that direction at the fixed scanner's value. Off (0) by
    /// default: on the scenario the faces put the body up to 9 cm off across the track at
    /// the turns, beyond the 6 cm a guarantee must keep (docs/PERFORMANCE.md).
    #[serde(default = "default_body_across_sigma")]
    pub body_across_sigma_m: f64,
    /// How well the fixed scanner measures the height of the probe's roof from its mast
    /// (one sigma, metres); it stands in for the registration's height when the scene
    /// leaves that open (little floor in the probe's view). 0: never.
    #[serde(default = "default_body_top_sigma")]
    pub body_top_sigma_m: f64,
    /// How well the floor the base map surveyed gives the vehicle's height (one sigma,
    /// metres): the bottom of the body box (`vehicle_size_m` centred at
    /// `body_centre_in_vehicle_m`) stands on it, up to tyres, suspension and the floor's
    /// unevenness. It stands in for the registration's height when the scene leaves that
    /// open and the fixed scanner did not see the roof. 0: never.
    #[serde(default = "default_ground_contact_sigma")]
    pub ground_contact_sigma_m: f64,
    /// Centre of the vehicle body in the vehicle frame (where the identified centroid is
    /// put for the initial alignment).
    #[serde(default)]
    pub body_centre_in_vehicle_m: [f64; 3],
    #[serde(default)]
    pub gicp: GicpConfig,
    /// Fixed frames at offsets -k..+k of the mobile stamp enter the time guarantee; default
    /// the search window in frames plus one (a neighbour for the parabola at its edge).
    #[serde(default)]
    pub time_k: Option<u32>,
    /// Half-width of the time search window; default `mobile_clock_sigma_ms` (NTP's 100 ms).
    #[serde(default)]
    pub time_window_ms: Option<f64>,
    #[serde(default = "default_time_dist")]
    pub time_max_distance_m: f32,
    #[serde(default = "default_time_ratio")]
    pub time_max_ratio: f64,
    #[serde(default = "default_time_iso")]
    pub time_min_isotropy: f64,
    /// A fixed frame's dynamic point within this of the probe body (placed at the
    /// registered pose) is a body point of the time guarantee.
    #[serde(default = "default_time_body_gate")]
    pub time_body_gate_m: f32,
    /// The body enters the time guarantee when the mean over its points of (face normal .
    /// heading)^2 is at least this: its motion along the heading is what shows the time.
    #[serde(default = "default_time_heading_normal")]
    pub time_min_heading_normal: f64,
    /// The body enters the time guarantee when the window's fixed frames hold at least this
    /// much of it facing its heading: the sum over its points of (face normal . heading)^2.
    #[serde(default = "default_time_body_weight")]
    pub time_min_body_weight: f64,
    /// The body's RMSE at the best offset at most this (m), or the time is not guaranteed.
    #[serde(default = "default_time_body_rmse")]
    pub time_max_body_rmse_m: f64,
    /// Added in quadrature to the time guarantee's statistical sigma (correlated points).
    #[serde(default = "default_time_floor")]
    pub time_sigma_floor_ms: f64,
    /// The registration's along-track error (one sigma, metres) that the time sigma takes
    /// in: at speed v it is a time error of this / v. The default is the mean position
    /// residual measured after registration on the scenario (docs/PERFORMANCE.md).
    #[serde(default = "default_time_position_sigma")]
    pub time_position_sigma_m: f64,
    /// The stated uncertainty of the mobile stamps before the guarantee.
    #[serde(default = "default_mobile_sigma")]
    pub mobile_clock_sigma_ms: f64,
    /// Dynamic-layer voxels expire this long after their time bin.
    #[serde(default = "default_ttl")]
    pub dynamic_ttl_s: f64,
    /// Where guarantee.jsonl, map.pcd, map.png and map.json go.
    pub output: PathBuf,
}

fn default_voxel() -> f64 {
    0.05
}
fn default_min_fraction() -> f32 {
    0.5
}
fn default_dynamic_radius() -> f32 {
    0.2
}
fn default_body_top_sigma() -> f64 {
    0.02
}
fn default_ground_contact_sigma() -> f64 {
    // A car's ride height varies by 1-2 cm with load and tyre pressure; a paved floor
    // within a few metres is flat to about 1 cm.
    0.025
}
fn default_body_across_sigma() -> f64 {
    0.0
}
fn default_ground_clearance() -> f32 {
    0.15
}
fn default_max_range() -> f32 {
    40.0
}
fn default_cluster_tol() -> f32 {
    0.3
}
fn default_cluster_min() -> usize {
    20
}
fn default_gate() -> f32 {
    3.0
}
fn default_size_min_fraction() -> f32 {
    0.3
}
fn default_size_margin() -> f32 {
    0.5
}
fn default_time_dist() -> f32 {
    1.0
}
fn default_time_ratio() -> f64 {
    twinfuse_spatial::TimeSettings::default().max_ratio
}
fn default_time_iso() -> f64 {
    twinfuse_spatial::TimeSettings::default().min_isotropy
}
fn default_time_body_gate() -> f32 {
    twinfuse_spatial::TimeSettings::default().body_gate
}
fn default_time_heading_normal() -> f64 {
    twinfuse_spatial::TimeSettings::default().min_heading_normal
}
fn default_time_body_weight() -> f64 {
    twinfuse_spatial::TimeSettings::default().min_body_weight
}
fn default_time_body_rmse() -> f64 {
    twinfuse_spatial::TimeSettings::default().max_body_rmse
}
fn default_time_position_sigma() -> f64 {
    0.015
}
fn default_time_floor() -> f64 {
    5.0
}
fn default_mobile_sigma() -> f64 {
    100.0
}
fn default_ttl() -> f64 {
    10.0
}

impl RoadsideConfig {
    /// k of the time window for frames of `period_ns`.
    pub fn time_k_for(&self, period_ns: i64) -> u32 {
        self.time_k.unwrap_or_else(|| {
            let window_ns = self.time_window_ms.unwrap_or(self.mobile_clock_sigma_ms) * 1e6;
            ((window_ns / period_ns.max(1) as f64).ceil() as u32).saturating_add(1)
        })
    }
}

fn key(k: &str) -> String {
    format!("roadside.{k}")
}

fn non_negative(v: f64, k: &str) -> Result<(), Fault> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err((key(k), "must be >= 0".into()))
    }
}

fn positive(v: f64, k: &str) -> Result<(), Fault> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err((key(k), format!("must be a positive number, got {v}")))
    }
}

pub(super) fn validate(cfg: &Config) -> Result<(), Fault> {
    let Some(r) = &cfg.roadside else {
        return Ok(());
    };
    for (k, name) in [("fixed", &r.fixed), ("probe", &r.probe)] {
        match cfg.sensors.iter().find(|s| &s.name == name) {
            None => return Err((key(k), format!("no sensor named `{name}`"))),
            Some(s) if s.kind != SensorKind::Livox => {
                return Err((key(k), format!("`{name}` is not a Livox sensor")));
            }
            Some(_) => {}
        }
    }
    let period = |name: &str| {
        cfg.sensors
            .iter()
            .find(|s| s.name == name)
            .and_then(|s| s.livox.as_ref())
            .map(|l| l.frame_period_ns())
    };
    if period(&r.fixed) != period(&r.probe) {
        return Err((
            key("probe"),
            "its livox.frame_period_ms must equal the fixed scanner's: the time guarantee \
             counts offsets in frames"
                .into(),
        ));
    }
    if r.fixed == r.probe {
        return Err((key("probe"), "must differ from `fixed`".into()));
    }
    for (k, name) in [("gnss", &r.gnss), ("ahrs", &r.ahrs)] {
        if cfg.serial_index(name).is_none() {
            return Err((key(k), format!("no serial device named `{name}`")));
        }
    }
    let p = &r.fixed_pose;
    let pose = [
        ("lat_deg", p.lat_deg),
        ("lon_deg", p.lon_deg),
        ("h_m", p.h_m),
        ("heading_deg", p.heading_deg),
        ("pitch_deg", p.pitch_deg),
        ("roll_deg", p.roll_deg),
    ];
    if let Some((k, v)) = pose.iter().find(|(_, v)| !v.is_finite()) {
        return Err((key(&format!("fixed_pose.{k}")), format!("not finite: {v}")));
    }
    if !(-90.0..=90.0).contains(&p.lat_deg) {
        return Err((key("fixed_pose.lat_deg"), "must be in -90..=90".into()));
    }
    match r.map_frame {
        MapFrameConfig::Jprcs { jprcs_zone } if !(1..=19).contains(&jprcs_zone) => {
            return Err((key("map_frame.jprcs_zone"), "must be 1..=19".into()));
        }
        MapFrameConfig::Enu { enu_origin } if !enu_origin.iter().all(|v| v.is_finite()) => {
            return Err((key("map_frame.enu_origin"), "values must be finite".into()));
        }
        _ => {}
    }
    if let Some(o) = r.site_origin
        && !o.iter().all(|v| v.is_finite())
    {
        return Err((key("site_origin"), "values must be finite".into()));
    }
    if !(r.voxel_m > 0.0 && r.voxel_m <= 1.0) {
        return Err((
            key("voxel_m"),
            "must be in (0, 1] m (0.02, 0.05, 0.10)".into(),
        ));
    }
    match &r.base_map {
        BaseMapSource::Seconds { seconds } => positive(*seconds, "base_map.seconds")?,
        BaseMapSource::Pcd { pcd } if pcd.as_os_str().is_empty() => {
            return Err((key("base_map.pcd"), "must name a file".into()));
        }
        BaseMapSource::Pcd { .. } => {}
    }
    if !(0.0..=1.0).contains(&r.base_map_min_fraction) {
        return Err((key("base_map_min_fraction"), "must be in 0..=1".into()));
    }
    positive(f64::from(r.dynamic_radius_m), "dynamic_radius_m")?;
    non_negative(r.body_across_sigma_m, "body_across_sigma_m")?;
    non_negative(r.body_top_sigma_m, "body_top_sigma_m")?;
    non_negative(r.ground_contact_sigma_m, "ground_contact_sigma_m")?;
    non_negative(f64::from(r.ground_clearance_m), "ground_clearance_m")?;
    positive(f64::from(r.max_range_m), "max_range_m")?;
    positive(f64::from(r.cluster_tolerance_m), "cluster_tolerance_m")?;
    if r.cluster_min_points == 0 {
        return Err((key("cluster_min_points"), "must be at least 1".into()));
    }
    positive(f64::from(r.identify_gate_m), "identify_gate_m")?;
    for (i, v) in r.vehicle_size_m.iter().enumerate() {
        positive(f64::from(*v), &format!("vehicle_size_m[{i}]"))?;
    }
    if !(0.0..=1.0).contains(&r.vehicle_size_min_fraction) {
        return Err((key("vehicle_size_min_fraction"), "must be in 0..=1".into()));
    }
    non_negative(f64::from(r.vehicle_size_margin_m), "vehicle_size_margin_m")?;
    if !r.body_centre_in_vehicle_m.iter().all(|v| v.is_finite()) {
        return Err((
            key("body_centre_in_vehicle_m"),
            "values must be finite".into(),
        ));
    }
    let g = &r.gicp;
    positive(f64::from(g.voxel_m), "gicp.voxel_m")?;
    if g.k < 3 {
        return Err((key("gicp.k"), "must be at least 3".into()));
    }
    positive(g.max_correspondence_m, "gicp.max_correspondence_m")?;
    if g.max_iterations == 0 {
        return Err((key("gicp.max_iterations"), "must be at least 1".into()));
    }
    if !(0.0..=1.0).contains(&g.min_inlier_ratio) {
        return Err((key("gicp.min_inlier_ratio"), "must be in 0..=1".into()));
    }
    non_negative(g.min_relative_eigenvalue, "gicp.min_relative_eigenvalue")?;
    non_negative(
        g.weak_tilt_min_relative_eigenvalue,
        "gicp.weak_tilt_min_relative_eigenvalue",
    )?;
    positive(g.max_shift_m, "gicp.max_shift_m")?;
    positive(g.max_position_sigma_m, "gicp.max_position_sigma_m")?;
    non_negative(g.position_sigma_floor_m, "gicp.position_sigma_floor_m")?;
    non_negative(g.rotation_sigma_floor_deg, "gicp.rotation_sigma_floor_deg")?;
    non_negative(f64::from(g.coverage_m), "gicp.coverage_m")?;
    if let Some(k) = r.time_k
        && !(1..=50).contains(&k)
    {
        return Err((key("time_k"), "must be 1..=50".into()));
    }
    if let Some(w) = r.time_window_ms {
        positive(w, "time_window_ms")?;
    }
    positive(f64::from(r.time_max_distance_m), "time_max_distance_m")?;
    if !(r.time_max_ratio > 0.0 && r.time_max_ratio <= 1.0) {
        return Err((key("time_max_ratio"), "must be in (0, 1]".into()));
    }
    if !(0.0..=1.0).contains(&r.time_min_isotropy) {
        return Err((key("time_min_isotropy"), "must be in 0..=1".into()));
    }
    positive(f64::from(r.time_body_gate_m), "time_body_gate_m")?;
    positive(r.time_max_body_rmse_m, "time_max_body_rmse_m")?;
    if !(0.0..=1.0).contains(&r.time_min_heading_normal) {
        return Err((key("time_min_heading_normal"), "must be in 0..=1".into()));
    }
    non_negative(r.time_min_body_weight, "time_min_body_weight")?;
    non_negative(r.time_position_sigma_m, "time_position_sigma_m")?;
    non_negative(r.time_sigma_floor_ms, "time_sigma_floor_ms")?;
    positive(r.mobile_clock_sigma_ms, "mobile_clock_sigma_ms")?;
    non_negative(r.dynamic_ttl_s, "dynamic_ttl_s")?;
    if r.output.as_os_str().is_empty() {
        return Err((key("output"), "must name a directory".into()));
    }
    Ok(())
}
