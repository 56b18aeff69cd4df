//! The spatiotemporal guarantee stage of the loop (issue 7): a fixed, surveyed roadside Livox
//! vouches for a probe vehicle's Livox. Per mobile frame: identification with the GNSS hint,
//! initial alignment with the AHRS, data cleaning, G-ICP (position), the RMSE curve over the
//! fixed frames around its stamp (time), then integration of guaranteed frames into the 4D map.
//!
//! Steps live in their own modules (buffers, preprocess, identify, register, timeguard,
//! integrate); this one orders them, counts why frames fail and writes the records.

pub mod buffers;
mod cpu;
mod frame;
pub mod identify;
pub mod integrate;
mod interpolate;
pub mod preprocess;
mod reasons;
pub mod record;
pub mod register;
pub mod settings;
pub mod synthetic;
pub mod timeguard;
mod topview;

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Vector3};
use twinfuse_spatial::{BaseMap, BaseMapBuilder, VoxelGrid};

use crate::batch::PointBatch;
use crate::config::{BaseMapSource, Config, RoadsideConfig};
use crate::map4d::{Map4d, Region};
use crate::nav::NavRecord;
use crate::scan::SensorId;
use crate::time::Timestamp;

use buffers::{FixedFrames, NavHistory, PendingMobile};
use preprocess::{BaseMapState, FixedPreprocessor};
use record::{
    BASE_MAP_PCD_FILE, GuaranteeLog, GuaranteeRecord, MAP_INFO_FILE, MAP_PCD_FILE, MAP_PNG_FILE,
    MapInfo, OutputError,
};
pub use settings::{SetupError, StageSettings};

/// The base map's voxel is the configured one, but never finer than this (metres).
pub const BASE_MAP_MIN_VOXEL_M: f32 = 0.05;

/// Why frames were not guaranteed, and what was integrated, over the run.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RoadsideStats {
    pub fixed_frames: u64,
    pub mobile_frames: u64,
    pub guaranteed: u64,
    pub position_guaranteed: u64,
    pub time_guaranteed: u64,
    pub no_base_map: u64,
    pub no_nav: u64,
    pub no_fixed_frame: u64,
    pub period_mismatch: u64,
    pub not_identified: u64,
    pub position_not_guaranteed: u64,
    pub time_not_guaranteed: u64,
    pub integrated_static_points: u64,
    pub integrated_dynamic_points: u64,
    pub fixes_without_lever_arm: u64,
    pub unusable_fixes: u64,
    pub output_errors: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum RoadsideSetupError {
    #[error(transparent)]
    Settings(#[from] SetupError),
    #[error("roadside.{key}: {message}")]
    Config { key: &'static str, message: String },
    #[error("roadside.base_map.pcd: {0}")]
    BaseMap(String),
    #[error("roadside.output: {0}")]
    Output(#[from] OutputError),
}

pub struct RoadsideStage {
    s: StageSettings,
    fixed_id: SensorId,
    probe_id: SensorId,
    gnss: String,
    ahrs: String,
    period_ns: i64,
    fixed_pre: FixedPreprocessor,
    mobile_grid: VoxelGrid,
    base: BaseMapState,
    fixed: FixedFrames,
    pending: PendingMobile,
    nav: NavHistory,
    map: Map4d,
    log: Option<GuaranteeLog>,
    out_dir: Option<PathBuf>,
    track: Vec<Vector3<f64>>,
    newest_done: Option<Timestamp>,
    pub stats: RoadsideStats,
}

impl RoadsideStage {
    /// From a validated config: sensor ids are positions in the config's sensor list.
    pub fn from_config(cfg: &Config) -> Result<Option<Self>, RoadsideSetupError> {
        let Some(r) = &cfg.roadside else {
            return Ok(None);
        };
        let bad = |key, message: &str| RoadsideSetupError::Config {
            key,
            message: message.into(),
        };
        let fixed_id = cfg
            .sensor_index(&r.fixed)
            .ok_or_else(|| bad("fixed", "no such sensor"))?;
        let probe_id = cfg
            .sensor_index(&r.probe)
            .ok_or_else(|| bad("probe", "no such sensor"))?;
        let period = |i: usize| {
            cfg.sensors
                .get(i)
                .and_then(|s| s.livox.as_ref())
                .map(|l| l.frame_period_ns())
        };
        let period_ns = period(fixed_id).ok_or_else(|| bad("fixed", "not a Livox sensor"))?;
        let vehicle_t_lidar = cfg
            .sensors
            .get(probe_id)
            .map(|s| s.extrinsic.vehicle_t_sensor())
            .unwrap_or_else(Isometry3::identity);
        let base =
            match &r.base_map {
                BaseMapSource::Pcd { pcd } => {
                    let path = cfg.resolve(pcd);
                    Some(BaseMap::load_pcd(&path).map_err(|e| {
                        RoadsideSetupError::BaseMap(format!("{}: {e}", path.display()))
                    })?)
                }
                BaseMapSource::Seconds { .. } => None,
            };
        let mut stage = Self::new(
            r,
            fixed_id as SensorId,
            probe_id as SensorId,
            vehicle_t_lidar,
            period_ns,
            base,
        )?;
        let dir = cfg.resolve(&r.output);
        stage.log = Some(GuaranteeLog::create(&dir)?);
        stage.out_dir = Some(dir);
        Ok(Some(stage))
    }

    /// A stage writing no files (tests, benches): records only go to `poll`'s callback.
    /// `base` is a loaded base map; `None` builds it from the first frames as configured.
    pub fn new(
        r: &RoadsideConfig,
        fixed_id: SensorId,
        probe_id: SensorId,
        vehicle_t_lidar: Isometry3<f64>,
        period_ns: i64,
        base: Option<BaseMap>,
    ) -> Result<Self, RoadsideSetupError> {
        let s = StageSettings::new(r, vehicle_t_lidar, period_ns)?;
        let voxel_err = || RoadsideSetupError::Config {
            key: "voxel_m",
            message: "must be positive".into(),
        };
        let fixed_pre = FixedPreprocessor::new(s.voxel_m).ok_or_else(voxel_err)?;
        let mobile_grid = VoxelGrid::new(s.voxel_m).ok_or_else(voxel_err)?;
        let base = match (base, &r.base_map) {
            (Some(map), _) => BaseMapState::from_map(map, &s),
            (None, BaseMapSource::Seconds { seconds }) => BaseMapState::Building {
                // Why not finer than 5 cm: a non-repetitive scanner hits a 2 cm voxel of a
                // static surface in too few frames of the build for its sightings to span
                // the share that makes it scenery; at voxel 2 cm the map lost most of the
                // far garden and G-ICP then converged decimetres off.
                builder: BaseMapBuilder::new(s.voxel_m.max(BASE_MAP_MIN_VOXEL_M))
                    .ok_or_else(voxel_err)?,
                until: Timestamp::default(),
                started: None,
                seconds_ns: (seconds * 1e9) as i64,
            },
            (None, BaseMapSource::Pcd { .. }) => {
                BaseMapState::Failed("base map PCD not loaded".into())
            }
        };
        let map = Map4d::new(s.map).map_err(|e| RoadsideSetupError::Config {
            key: "voxel_m",
            message: e.to_string(),
        })?;
        Ok(Self {
            fixed_id,
            probe_id,
            gnss: r.gnss.clone(),
            ahrs: r.ahrs.clone(),
            period_ns,
            fixed_pre,
            mobile_grid,
            base,
            fixed: FixedFrames::default(),
            pending: PendingMobile::default(),
            nav: NavHistory::default(),
            map,
            log: None,
            out_dir: None,
            track: Vec::new(),
            newest_done: None,
            stats: RoadsideStats::default(),
            s,
        })
    }

    pub fn settings(&self) -> &StageSettings {
        &self.s
    }

    pub fn map(&self) -> &Map4d {
        &self.map
    }

    /// True for the batches of the fixed or the probe scanner.
    pub fn wants(&self, sensor: SensorId) -> bool {
        sensor == self.fixed_id || sensor == self.probe_id
    }

    /// A finished Livox frame of either scanner.
    pub fn push_batch(&mut self, b: PointBatch) {
        if b.sensor == self.fixed_id {
            self.push_fixed(&b);
        } else if b.sensor == self.probe_id {
            self.stats.mobile_frames += 1;
            self.pending.push(b);
        }
    }

    fn push_fixed(&mut self, b: &PointBatch) {
        self.stats.fixed_frames += 1;
        let frame = self
            .fixed_pre
            .process(b, &self.s, self.base.ready().map(|r| &r.map));
        if matches!(self.base, BaseMapState::Building { .. }) {
            let in_map = self.fixed_pre.last_in_map().to_vec();
            if self.base.add(b.stamp.t, &in_map, &self.s) {
                self.save_base_map();
            }
        }
        let newest = frame.stamp;
        self.fixed.push(frame);
        let keep = i64::from(2 * self.s.time_k + 10) * self.period_ns;
        self.fixed.drop_before(newest.saturating_add_ns(-keep));
    }

    /// Writes the base map just built into the output directory, so later runs at this site
    /// can load it (`base_map = { pcd = ... }`) and guarantee from their first frame instead
    /// of building it again. Written when built, not at the end: a daemon runs for days.
    fn save_base_map(&mut self) {
        let (Some(dir), Some(ready)) = (&self.out_dir, self.base.ready()) else {
            return;
        };
        let path = dir.join(BASE_MAP_PCD_FILE);
        if let Err(e) = ready.map.save_pcd(&path) {
            self.stats.output_errors += 1;
            tracing::warn!("roadside: {}: {e}", path.display());
        }
    }

    /// A record of the nav stream (only the configured GNSS and AHRS are kept).
    pub fn push_nav(&mut self, r: &NavRecord) {
        self.nav.push(r, &self.gnss, &self.ahrs);
        self.stats.fixes_without_lever_arm = self.nav.fixes_without_lever_arm;
        self.stats.unusable_fixes = self.nav.unusable_fixes;
    }

    /// Guarantees every waiting mobile frame whose window of fixed frames is complete, or
    /// whose window's last frame is overdue at loop time `now`; `emit` sees each record.
    pub fn poll(&mut self, now: Timestamp, mut emit: impl FnMut(&GuaranteeRecord)) {
        let window_ns = i64::from(self.s.time_k) * self.period_ns;
        while let Some(front) = self.pending.front() {
            let end = front.stamp.t.saturating_add_ns(window_ns);
            let nav_end = front.stamp.t.saturating_add_ns(frame::MOTION_HALF_NS);
            let complete =
                self.fixed.newest_stamp().is_some_and(|t| t >= end) && self.nav.covers(nav_end);
            let overdue = now >= end.max(nav_end).saturating_add_ns(3 * self.period_ns);
            let building = matches!(self.base, BaseMapState::Building { .. });
            // While the base map is built a frame waits for it, until it is overdue; so it
            // does for the fixed frames of its time window and for the nav around it.
            if !(overdue || (complete && !building)) {
                break;
            }
            let Some(b) = self.pending.pop() else { break };
            let rec = self.guarantee(&b);
            self.newest_done = Some(self.newest_done.map_or(b.stamp.t, |t| t.max(b.stamp.t)));
            if let Some(log) = &mut self.log
                && let Err(e) = log.write(&rec)
            {
                self.stats.output_errors += 1;
                if self.stats.output_errors <= 5 {
                    tracing::warn!("roadside: {e}");
                }
            }
            emit(&rec);
        }
        if let Some(t) = self.newest_done {
            self.map.expire(t);
            self.nav.drop_before(t.saturating_add_ns(-2_000_000_000));
        }
    }

    /// End of the run: every waiting frame is guaranteed with what is there, then the map
    /// is written (when the stage has an output directory).
    pub fn finish(&mut self, mut emit: impl FnMut(&GuaranteeRecord)) -> Result<(), OutputError> {
        self.poll(Timestamp::from_ns(i64::MAX), &mut emit);
        let Some(dir) = self.out_dir.clone() else {
            return Ok(());
        };
        self.write_map(&dir)
    }

    /// Writes map.pcd, map.png and map.json into `dir`.
    pub fn write_map(&self, dir: &Path) -> Result<(), OutputError> {
        std::fs::create_dir_all(dir).map_err(|e| OutputError::new(dir, e))?;
        let all = self.map.query(
            &Region::everywhere(),
            Timestamp::from_ns(i64::MIN)..=Timestamp::from_ns(i64::MAX),
        );
        let pcd = dir.join(MAP_PCD_FILE);
        std::fs::write(&pcd, crate::map4d::encode_pcd(&all))
            .map_err(|e| OutputError::new(&pcd, e))?;
        topview::write_top_view(&dir.join(MAP_PNG_FILE), &all, &self.track)?;
        let mut info = MapInfo::new(
            &self.s.site.frame,
            self.s.site.origin.into(),
            self.s.map.voxel_m,
            self.period_ns,
        );
        info.static_voxels = self.map.static_voxels();
        info.dynamic_voxels = self.map.dynamic_voxels();
        let path = dir.join(MAP_INFO_FILE);
        let json = serde_json::json!({ "map": info, "stats": self.stats });
        let text = serde_json::to_string_pretty(&json)
            .map_err(|e| OutputError::new(&path, std::io::Error::other(e)))?;
        std::fs::write(&path, text + "\n").map_err(|e| OutputError::new(&path, e))
    }

    /// The probe LiDAR positions of the guaranteed frames (map frame).
    pub fn track(&self) -> &[Vector3<f64>] {
        &self.track
    }
}
