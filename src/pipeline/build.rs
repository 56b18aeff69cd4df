//! Builds the processing core from a [`Config`]: reads each sensor's metadata (file or
//! HTTP), makes its source and route, sets up the fusion stage and the sink workers.

use std::net::{IpAddr, SocketAddr};
use std::time::Duration;

use twinfuse_ouster::{PacketFormat, SensorInfo};

use crate::config::{Config, PtpTimescale, SensorConfig, SinkFormat, SinkInput};
use crate::fuse::merge::{MergeSensor, destagger_azimuth_offset_deg};
use crate::ingest::{OusterConfigRequest, OusterHttp};
use crate::sink::{DirectorySink, DropPolicy, NavJsonlSink, PngOptions, SinkFormats, SinkWorker};
use crate::time::HostClock;

use super::fusion_stage::FusionStage;
use super::ouster_source::OusterSource;
use super::processor::Processor;
use super::route::{RouteEntry, Router};

const HTTP_TIMEOUT: Duration = Duration::from_secs(5);

#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("sensor `{sensor}` (key sensor[{index}].metadata): {path}: {message}")]
    MetadataFile {
        sensor: String,
        index: usize,
        path: String,
        message: String,
    },
    #[error("sensor `{sensor}` at {host}: {message}")]
    MetadataHttp {
        sensor: String,
        host: String,
        message: String,
    },
    #[error(transparent)]
    Source(#[from] super::ouster_source::SourceError),
    #[error(transparent)]
    Fusion(#[from] super::fusion_stage::FusionSetupError),
    #[error(transparent)]
    Serial(#[from] super::serial_source::SerialSetupError),
    #[error(transparent)]
    Roadside(#[from] crate::roadside::RoadsideSetupError),
    #[error("fusion: sensors have different frame rates ({0} Hz and {1} Hz)")]
    MixedRates(u32, u32),
    #[error("sink[{index}] at {path}: {message}")]
    Sink {
        index: usize,
        path: String,
        message: String,
    },
}

/// One sensor's metadata and where its UDP streams are expected.
#[derive(Clone, Debug)]
pub struct SensorSetup {
    pub info: SensorInfo,
    pub lidar_bind: SocketAddr,
    pub imu_bind: SocketAddr,
}

/// Reads (and, live, pushes configuration to) every sensor's metadata.
/// Only Ouster sensors have metadata; the setups follow [`Config::ouster_only`]'s order.
pub fn load_sensors(cfg: &Config, live: bool) -> Result<Vec<SensorSetup>, BuildError> {
    let cfg = &cfg.ouster_only();
    cfg.sensors
        .iter()
        .enumerate()
        .map(|(i, s)| load_sensor(cfg, i, s, live))
        .collect()
}

fn load_sensor(
    cfg: &Config,
    index: usize,
    s: &SensorConfig,
    live: bool,
) -> Result<SensorSetup, BuildError> {
    let info = match (&s.metadata, &s.host) {
        (Some(p), host) if !live || host.is_none() => {
            let path = cfg.resolve(p);
            let file_err = |message: String| BuildError::MetadataFile {
                sensor: s.name.clone(),
                index,
                path: path.display().to_string(),
                message,
            };
            let text = std::fs::read_to_string(&path).map_err(|e| file_err(e.to_string()))?;
            SensorInfo::from_json(&text).map_err(|e| file_err(e.to_string()))?
        }
        (_, Some(host)) => fetch_over_http(s, host)?,
        (_, None) => {
            return Err(BuildError::MetadataFile {
                sensor: s.name.clone(),
                index,
                path: String::new(),
                message: "no metadata file and no host".into(),
            });
        }
    };
    let any = IpAddr::from([0, 0, 0, 0]);
    let lidar_port = s.port.unwrap_or(info.udp_port_lidar);
    Ok(SensorSetup {
        lidar_bind: s.bind.unwrap_or(SocketAddr::new(any, lidar_port)),
        imu_bind: s
            .imu_bind
            .unwrap_or(SocketAddr::new(any, info.udp_port_imu)),
        info,
    })
}

fn fetch_over_http(s: &SensorConfig, host: &str) -> Result<SensorInfo, BuildError> {
    let err = |message: String| BuildError::MetadataHttp {
        sensor: s.name.clone(),
        host: host.to_owned(),
        message,
    };
    let client = OusterHttp::new(host, HTTP_TIMEOUT);
    if let Some(c) = &s.configure {
        let req = OusterConfigRequest {
            udp_dest: c.udp_dest.clone(),
            udp_port_lidar: c.udp_port_lidar,
            udp_port_imu: c.udp_port_imu,
            lidar_mode: c.lidar_mode.clone(),
            timestamp_mode: c.timestamp_mode.clone(),
            udp_profile_lidar: c.udp_profile_lidar.clone(),
        };
        client.configure(&req).map_err(|e| err(e.to_string()))?;
    }
    let text = client.fetch_metadata().map_err(|e| err(e.to_string()))?;
    SensorInfo::from_json(&text).map_err(|e| err(format!("metadata: {e}")))
}

/// The router, the sources and the fusion stage; sinks are added by [`add_sinks`].
pub fn build_processor(cfg: &Config, setups: &[SensorSetup]) -> Result<Processor, BuildError> {
    let mut p = build_ouster(&cfg.ouster_only(), setups)?;
    super::livox_build::add_livox_sources(cfg, &mut p);
    add_roadside(cfg, &mut p)?;
    Ok(p)
}

/// Sets up the roadside guarantee stage when `cfg` has a `[roadside]` section and holds its
/// scanners (live builds the Ouster part from an Ouster-only config and calls this with the
/// full one).
pub fn add_roadside(cfg: &Config, p: &mut Processor) -> Result<(), BuildError> {
    let present = cfg
        .roadside
        .as_ref()
        .is_some_and(|r| cfg.sensor_index(&r.fixed).is_some());
    if present && let Some(stage) = crate::roadside::RoadsideStage::from_config(cfg)? {
        p.set_roadside(stage);
    }
    Ok(())
}

fn build_ouster(cfg: &Config, setups: &[SensorSetup]) -> Result<Processor, BuildError> {
    // Replay cannot know the capture host's clock; live replaces this with the probe's.
    let host = HostClock::configured((cfg.daemon.host_clock_sigma_ms * 1e6) as i64);
    let mut sources = Vec::with_capacity(setups.len());
    let mut routes = Vec::with_capacity(setups.len());
    for (i, (s, setup)) in cfg.sensors.iter().zip(setups).enumerate() {
        let info = setup.info.clone();
        let format =
            PacketFormat::new(&info).map_err(|e| super::ouster_source::SourceError::Format {
                sensor: s.name.clone(),
                message: e.to_string(),
            })?;
        routes.push(RouteEntry {
            lidar_port: setup.lidar_bind.port(),
            imu_port: setup.imu_bind.port(),
            source: s.source,
            prod_sn: info.prod_sn,
            lidar_size: format.lidar_packet_size(),
            format,
        });
        let utc = s.ptp_timescale == PtpTimescale::Utc;
        sources.push(OusterSource::new(
            i as u16,
            &s.name,
            info,
            utc,
            host.clone(),
        )?);
    }
    let fusion = match &cfg.fusion {
        None => None,
        Some(f) => {
            let inputs: Vec<usize> = f
                .sensors
                .iter()
                .filter_map(|n| cfg.sensor_index(n))
                .collect();
            let fps = inputs
                .iter()
                .map(|&i| setups[i].info.lidar_mode.fps)
                .collect::<Vec<_>>();
            if let Some(w) = fps.windows(2).find(|w| w[0] != w[1]) {
                return Err(BuildError::MixedRates(w[0], w[1]));
            }
            let period_ns = 1_000_000_000 / i64::from(fps[0].max(1));
            let sensors = inputs
                .iter()
                .map(|&i| merge_sensor(i, &setups[i].info, cfg))
                .collect();
            Some(FusionStage::new(f, inputs, sensors, period_ns)?)
        }
    };
    let mut processor = Processor::new(Router::new(routes), sources, fusion);
    processor.set_serial(super::serial_source::SerialInput::from_config(cfg)?);
    Ok(processor)
}

fn merge_sensor(i: usize, info: &SensorInfo, cfg: &Config) -> MergeSensor {
    let width = info.format.columns_per_frame;
    let azimuth: Vec<f32> = info.beam_azimuth_angles.iter().map(|&a| a as f32).collect();
    let mut m = MergeSensor::new(
        i as u16,
        width,
        info.beam_altitude_angles
            .iter()
            .map(|&a| a as f32)
            .collect(),
        cfg.sensors[i].extrinsic.vehicle_t_sensor(),
    );
    m.azimuth_offset_deg =
        destagger_azimuth_offset_deg(&info.format.pixel_shift_by_row, &azimuth, width)
            .unwrap_or(0.0);
    m
}

/// Starts one worker per configured sink.
pub fn add_sinks(cfg: &Config, p: &mut Processor) -> Result<(), BuildError> {
    for (index, s) in cfg.sinks.iter().enumerate() {
        let path = cfg.resolve(&s.path);
        let err = |message: String| BuildError::Sink {
            index,
            path: path.display().to_string(),
            message,
        };
        if s.input == SinkInput::Nav {
            let sink = NavJsonlSink::new(&path).map_err(|e| err(e.to_string()))?;
            let worker = SinkWorker::spawn(
                &format!("sink[{index}]"),
                sink,
                s.queue,
                DropPolicy::DropNewest,
            )
            .map_err(|e| err(e.to_string()))?;
            p.add_sink(s.input, worker);
            continue;
        }
        let formats = SinkFormats {
            pcd: s.formats.contains(&SinkFormat::Pcd),
            npy: s.formats.contains(&SinkFormat::Npy),
            png: s.formats.contains(&SinkFormat::Png),
        };
        let png = PngOptions {
            row_repeat: s.png_row_scale,
            ..PngOptions::default()
        };
        let prefix = match s.input {
            SinkInput::Fused => "fused_",
            SinkInput::Scans => "scan_",
            SinkInput::Points => "points_",
            SinkInput::Nav => "nav_",
        };
        let sink =
            DirectorySink::new(&path, prefix, formats, png).map_err(|e| err(e.to_string()))?;
        let name = format!("sink[{index}]");
        let worker = SinkWorker::spawn(&name, sink, s.queue, DropPolicy::DropNewest)
            .map_err(|e| err(e.to_string()))?;
        p.add_sink(s.input, worker);
    }
    Ok(())
}
