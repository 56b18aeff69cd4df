//! The stage's files: one [`GuaranteeRecord`] per mobile frame in `guarantee.jsonl`, and
//! `map.json` naming the map frame. Both are read back by `twinfuse evaluate`, so they are
//! defined once here (Serialize and Deserialize).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use twinfuse_geo::{Geodetic, JprcsZone, LocalEnu, MapFrame};

pub const GUARANTEE_FILE: &str = "guarantee.jsonl";
pub const MAP_INFO_FILE: &str = "map.json";
pub const MAP_PCD_FILE: &str = "map.pcd";
pub const MAP_PNG_FILE: &str = "map.png";
/// The base map built from the fixed scanner's first frames (site-local, binary PCD).
pub const BASE_MAP_PCD_FILE: &str = "base_map.pcd";

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeodeticOut {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub h_m: f64,
}

impl From<Geodetic> for GeodeticOut {
    fn from(g: Geodetic) -> Self {
        Self {
            lat_deg: g.lat_deg,
            lon_deg: g.lon_deg,
            h_m: g.h_m,
        }
    }
}

/// Thread CPU time of each step for this frame, microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageCpu {
    /// The fixed frame at the mobile stamp (done when it arrived).
    pub preprocess_fixed_us: f64,
    pub preprocess_mobile_us: f64,
    pub identify_us: f64,
    pub align_clean_us: f64,
    pub register_us: f64,
    pub time_us: f64,
    pub integrate_us: f64,
    pub total_us: f64,
}

/// Point counts of the frame through the steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FramePoints {
    pub input: usize,
    pub far: usize,
    pub levelled: usize,
    pub on_moving_objects: usize,
    /// Dynamic points of the fixed frame dropped as newly seen ground before clustering.
    #[serde(default)]
    pub newly_seen_ground: usize,
    /// Mobile points not registered because the fixed scanner never saw their place.
    #[serde(default)]
    pub outside_fixed_view: usize,
    /// Registered mobile points near moving objects that entered the time guarantee (in
    /// the overlap of the fixed frames).
    pub time_points: usize,
    /// Dynamic points of the window's fixed frames within the gate of the probe body at the
    /// registered pose (over all frames), the time guarantee's other input.
    #[serde(default)]
    pub time_body_points: usize,
    pub integrated_static: usize,
    pub integrated_dynamic: usize,
}

/// One mobile frame's guarantee. Positions are map-frame coordinates (x east, y north,
/// z up, metres; JPRCS Y/X for a JPRCS map) with the site origin added back.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GuaranteeRecord {
    pub seq: u64,
    pub claimed_stamp_tai_ns: i64,
    /// The stated uncertainty of the claimed stamp (`mobile_clock_sigma_ms`).
    pub claimed_sigma_ns: i64,
    /// Both position and time guaranteed; only then was anything integrated.
    pub guaranteed: bool,
    /// Why not, naming the step ("identify: ...", "position: ...", "time: ...").
    pub reason: Option<String>,
    /// Forward speed (m/s) and yaw rate (rad/s) the frame was deskewed with; `None`: not
    /// deskewed (no GNSS track and AHRS yaw around the stamp).
    #[serde(default)]
    pub deskew: Option<[f64; 2]>,
    pub hint_position_m: Option<[f64; 3]>,
    pub identified_position_m: Option<[f64; 3]>,
    /// The LiDAR origin of the initial alignment (from the identification).
    pub initial_lidar_position_m: Option<[f64; 3]>,
    pub lidar_position_m: Option<[f64; 3]>,
    pub lidar_rotation_wxyz: Option<[f64; 4]>,
    pub lidar_geodetic: Option<GeodeticOut>,
    /// One-sigma of the LiDAR position per map axis, metres.
    pub position_sigma_m: Option<[f64; 3]>,
    /// One-sigma of the registration's rotation about the levelled vehicle's x (roll), y
    /// (pitch) and z (yaw) axes, degrees: the Hessian's with `gicp.rotation_sigma_floor_deg`
    /// added. A point at range r of this frame is off in the 4D map by about r times it
    /// (in radians).
    #[serde(default)]
    pub rotation_sigma_deg: Option<[f64; 3]>,
    pub inlier_ratio: Option<f64>,
    /// How far (horizontally, m) the registration moved the vehicle from the initial
    /// alignment, i.e. from where the fixed scanner saw the body.
    #[serde(default)]
    pub registration_shift_m: Option<f64>,
    /// The registration's smallest relative eigenvalue (the degeneracy check's measure) and
    /// the direction it belongs to, guaranteed or not.
    #[serde(default)]
    pub min_relative_eigenvalue: Option<f64>,
    #[serde(default)]
    pub weakest_direction: Option<String>,
    /// Directions the scene left open that the fixed scanner's view of the body gave
    /// instead ("TranslationY": across the track from its side, with `body_across_sigma_m`;
    /// "TranslationZ": height from its roof, with `body_top_sigma_m`, or from the surveyed
    /// floor under it, with `ground_contact_sigma_m`; `height_from` says which).
    #[serde(default)]
    pub held_from_fixed_view: Vec<String>,
    /// "roof" or "floor" when the height was held.
    #[serde(default)]
    pub height_from: Option<String>,
    /// "RotationX" or "RotationY": a roll or pitch weaker than the degeneracy check asks,
    /// judged with the height held (its relative eigenvalue is `min_relative_eigenvalue`).
    #[serde(default)]
    pub weak_tilt_accepted: Option<String>,
    pub gicp_iterations: Option<usize>,
    pub position_guaranteed: bool,
    pub position_reason: Option<String>,
    /// Estimated true time minus the claimed stamp, and its one sigma.
    pub time_offset_ns: Option<i64>,
    pub time_sigma_ns: Option<i64>,
    pub time_guaranteed: bool,
    pub time_reason: Option<String>,
    pub time_ratio: Option<f64>,
    /// Normal isotropy of the mobile points' overlap; `None` when none was in it.
    pub time_isotropy: Option<f64>,
    /// Mean over the body points of (face normal . heading)^2; `None` without body points.
    #[serde(default)]
    pub time_heading_normal: Option<f64>,
    /// RMSE (m) of the body points at the best offset; `None` when the body did not enter.
    #[serde(default)]
    pub time_body_rmse_m: Option<f64>,
    /// RMSE (m) per fixed frame of the window, by offset.
    pub time_rmse_m: Vec<(i32, f64)>,
    pub guaranteed_stamp_tai_ns: Option<i64>,
    pub points: FramePoints,
    pub cpu: StageCpu,
}

/// `map.json`: what frame the map's coordinates are in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapInfo {
    /// "jprcs" or "enu".
    pub frame: String,
    pub jprcs_zone: Option<u8>,
    pub epsg: Option<u32>,
    pub enu_origin: Option<GeodeticOut>,
    pub axes: String,
    /// Subtracted inside the stage; the files hold full map coordinates.
    pub site_origin_m: [f64; 3],
    pub voxel_m: f64,
    pub frame_period_ns: i64,
    pub static_voxels: usize,
    pub dynamic_voxels: usize,
}

impl MapInfo {
    pub fn new(frame: &MapFrame, site_origin_m: [f64; 3], voxel_m: f64, period_ns: i64) -> Self {
        let (name, zone, origin) = match frame {
            MapFrame::Jprcs(z) => ("jprcs", Some(z.zone()), None),
            MapFrame::Enu(e) => ("enu", None, Some(GeodeticOut::from(e.origin()))),
        };
        Self {
            frame: name.into(),
            jprcs_zone: zone,
            epsg: match frame {
                MapFrame::Jprcs(z) => Some(z.epsg()),
                MapFrame::Enu(_) => None,
            },
            enu_origin: origin,
            axes: "x=east y=north z=up (m)".into(),
            site_origin_m,
            voxel_m,
            frame_period_ns: period_ns,
            static_voxels: 0,
            dynamic_voxels: 0,
        }
    }

    /// The map frame back, for the evaluator.
    pub fn map_frame(&self) -> Result<MapFrame, String> {
        match (self.frame.as_str(), self.jprcs_zone, self.enu_origin) {
            ("jprcs", Some(z), _) => JprcsZone::new(z)
                .map(MapFrame::Jprcs)
                .map_err(|e| e.to_string()),
            ("enu", _, Some(o)) => LocalEnu::new(Geodetic::new(o.lat_deg, o.lon_deg, o.h_m))
                .map(MapFrame::Enu)
                .map_err(|e| e.to_string()),
            (f, ..) => Err(format!("frame `{f}` without its zone or origin")),
        }
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct OutputError {
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

impl OutputError {
    pub fn new(path: &Path, source: std::io::Error) -> Self {
        Self {
            path: path.to_owned(),
            source,
        }
    }
}

/// `guarantee.jsonl`, one line per mobile frame, flushed per line so it can be followed.
pub struct GuaranteeLog {
    path: PathBuf,
    out: BufWriter<File>,
    line: Vec<u8>,
}

impl GuaranteeLog {
    pub fn create(dir: &Path) -> Result<Self, OutputError> {
        std::fs::create_dir_all(dir).map_err(|e| OutputError::new(dir, e))?;
        let path = dir.join(GUARANTEE_FILE);
        let file = File::create(&path).map_err(|e| OutputError::new(&path, e))?;
        Ok(Self {
            path,
            out: BufWriter::new(file),
            line: Vec::with_capacity(1024),
        })
    }

    pub fn write(&mut self, r: &GuaranteeRecord) -> Result<(), OutputError> {
        self.line.clear();
        serde_json::to_writer(&mut self.line, r)
            .map_err(|e| OutputError::new(&self.path, std::io::Error::other(e)))?;
        self.line.push(b'\n');
        let err = |e| OutputError::new(&self.path, e);
        self.out.write_all(&self.line).map_err(err)?;
        self.out.flush().map_err(err)
    }
}
