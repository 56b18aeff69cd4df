//! One Ouster sensor inside the processing loop: its packets go through the sans-IO
//! driver (frame assembly, XYZ), its stamps through its clock model, and out come
//! destaggered [`Scan`]s on the common timebase.

use twinfuse_ouster::{
    FrameAssembler, LidarFrame, LidarPacket, PacketError, PacketFormat, SensorInfo, TimestampMode,
    XyzLut, destagger,
};

use crate::scan::{Scan, SensorId};
use crate::time::{HostClock, SensorClock, SensorTimebase, Stamp, Timestamp};

#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("sensor `{sensor}`: metadata does not describe a usable packet format: {message}")]
    Format { sensor: String, message: String },
}

/// Per-sensor counters, reported by `inspect` and at the end of a run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SourceStats {
    pub lidar_packets: u64,
    pub imu_packets: u64,
    pub lidar_errors: u64,
    pub imu_errors: u64,
    pub scans: u64,
    /// Scans dropped because no clock mapping existed yet for their stamps.
    pub unstamped_scans: u64,
}

pub struct OusterSource {
    pub id: SensorId,
    pub name: String,
    info: SensorInfo,
    format: PacketFormat,
    assembler: FrameAssembler,
    lut: XyzLut,
    clock: SensorClock,
    // Staggered XYZ scratch, reused for every frame.
    sx: Vec<f32>,
    sy: Vec<f32>,
    sz: Vec<f32>,
    stats: SourceStats,
    last: FrameTelemetry,
}

/// What the newest frame said about itself beyond its pixels: raw column time span and
/// the sensor's alert, thermal and shot-limiting state (0 for LEGACY, which has no header).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct FrameTelemetry {
    pub first_column_ts: u64,
    pub last_column_ts: u64,
    pub column_ts_sum: u64,
    pub alert_flags: u8,
    pub countdown_thermal_shutdown: u8,
    pub countdown_shot_limiting: u8,
    pub thermal_shutdown: u8,
    pub shot_limiting: u8,
}

impl OusterSource {
    pub fn new(
        id: SensorId,
        name: &str,
        info: SensorInfo,
        ptp_utc: bool,
        host: HostClock,
    ) -> Result<Self, SourceError> {
        let err = |message: String| SourceError::Format {
            sensor: name.to_owned(),
            message,
        };
        let format = PacketFormat::new(&info).map_err(|e| err(e.to_string()))?;
        let assembler = FrameAssembler::new(&info).map_err(|e| err(e.to_string()))?;
        let lut = XyzLut::new(&info);
        let timebase = match info.timestamp_mode {
            TimestampMode::TimeFromPtp1588 => SensorTimebase::Ptp { utc: ptp_utc },
            _ => SensorTimebase::FreeRunning,
        };
        let n = info.format.pixels_per_column * info.format.columns_per_frame;
        Ok(Self {
            id,
            name: name.to_owned(),
            info,
            format,
            assembler,
            lut,
            clock: SensorClock::new(timebase, host),
            sx: vec![0.0; n],
            sy: vec![0.0; n],
            sz: vec![0.0; n],
            stats: SourceStats::default(),
            last: FrameTelemetry::default(),
        })
    }

    pub fn info(&self) -> &SensorInfo {
        &self.info
    }

    pub fn format(&self) -> &PacketFormat {
        &self.format
    }

    pub fn assembler(&self) -> &FrameAssembler {
        &self.assembler
    }

    pub fn clock(&self) -> &SensorClock {
        &self.clock
    }

    /// The host clock's newest state (live: from the periodic probe).
    pub fn set_host_clock(&mut self, host: HostClock) {
        self.clock.set_host(host);
    }

    pub fn stats(&self) -> &SourceStats {
        &self.stats
    }

    /// Raw column time span and sensor state of the newest scan.
    pub fn last_frame(&self) -> FrameTelemetry {
        self.last
    }

    /// One lidar datagram. Its last valid column's stamp against the receive time feeds the
    /// clock model: that column left the sensor last, so its queueing delay is smallest.
    pub fn on_lidar(&mut self, payload: &[u8], host_rx: Timestamp) -> Result<(), PacketError> {
        self.stats.lidar_packets += 1;
        if let Err(e) = self.assembler.push(payload) {
            self.stats.lidar_errors += 1;
            return Err(e);
        }
        // The view only checks the size, which the assembler just accepted.
        if let Ok(p) = LidarPacket::new_checked(payload, &self.format) {
            let last = (0..self.format.columns_per_packet())
                .rev()
                .find(|&c| p.column_valid(c));
            if let Some(c) = last {
                self.clock.observe(p.column_timestamp(c), host_rx);
            }
        }
        Ok(())
    }

    pub fn count_imu(&mut self, ok: bool) {
        self.stats.imu_packets += 1;
        if !ok {
            self.stats.imu_errors += 1;
        }
    }

    /// The next finished scan, if any.
    pub fn pop_scan(&mut self) -> Option<Scan> {
        while let Some(frame) = self.assembler.pop_frame() {
            if let Some(scan) = self.frame_to_scan(frame) {
                return Some(scan);
            }
        }
        None
    }

    /// At end of input: the oldest frame still being assembled; any further frames the
    /// flush released (held-back packets of a later frame) come from [`Self::pop_scan`].
    pub fn flush(&mut self) -> Option<Scan> {
        let frame = self.assembler.flush()?;
        self.frame_to_scan(frame)
    }

    fn frame_to_scan(&mut self, frame: LidarFrame) -> Option<Scan> {
        // One pass over the valid columns' raw times: span and sum for the report.
        let (mut first, mut last, mut sum, mut valid) = (u64::MAX, 0u64, 0u64, false);
        for (&t, _) in frame
            .column_timestamp
            .iter()
            .zip(&frame.column_valid)
            .filter(|(_, v)| **v)
        {
            (first, last, sum, valid) = (first.min(t), last.max(t), sum.wrapping_add(t), true);
        }
        self.last = FrameTelemetry {
            first_column_ts: if valid { first } else { 0 },
            last_column_ts: last,
            column_ts_sum: sum,
            alert_flags: frame.alert_flags,
            countdown_thermal_shutdown: frame.countdown_thermal_shutdown,
            countdown_shot_limiting: frame.countdown_shot_limiting,
            thermal_shutdown: frame.thermal_shutdown,
            shot_limiting: frame.shot_limiting,
        };
        let scan = if valid {
            build_scan(
                self.id,
                &self.info,
                &self.lut,
                &self.clock,
                &frame,
                first,
                [&mut self.sx, &mut self.sy, &mut self.sz],
            )
        } else {
            None
        };
        self.assembler.recycle(frame);
        match scan {
            Some(s) => {
                self.stats.scans += 1;
                Some(s)
            }
            None => {
                self.stats.unstamped_scans += 1;
                None
            }
        }
    }
}

/// Staggered driver frame -> destaggered, stamped Scan; `first` is the earliest valid
/// column's raw time. `None` when its clock cannot be mapped yet.
fn build_scan(
    id: SensorId,
    info: &SensorInfo,
    lut: &XyzLut,
    clock: &SensorClock,
    frame: &LidarFrame,
    first: u64,
    scratch: [&mut Vec<f32>; 3],
) -> Option<Scan> {
    let (h, w) = (frame.height, frame.width);
    let n = h * w;
    let stamp: Stamp = clock.map(first)?;
    let shifts = &info.format.pixel_shift_by_row;

    let [sx, sy, sz] = scratch;
    lut.compute(&frame.range_mm, sx, sy, sz);

    // Per-pixel time on the staggered grid: every pixel of a column shares its time.
    let mut t_stag = vec![0u32; n];
    for (c, (&ts, &valid)) in frame
        .column_timestamp
        .iter()
        .zip(&frame.column_valid)
        .enumerate()
    {
        if valid {
            let rel = u32::try_from(ts.saturating_sub(first)).unwrap_or(u32::MAX);
            for r in 0..h {
                t_stag[r * w + c] = rel;
            }
        }
    }

    let mut scan = Scan {
        sensor: id,
        frame_id: frame.frame_id,
        height: h,
        width: w,
        stamp,
        beam_altitude_deg: info
            .beam_altitude_angles
            .iter()
            .map(|&a| a as f32)
            .collect(),
        range_mm: vec![0; n],
        signal: vec![0; n],
        reflectivity: vec![0; n],
        near_ir: vec![0; n],
        x: vec![0.0; n],
        y: vec![0.0; n],
        z: vec![0.0; n],
        t_rel_ns: vec![0; n],
        valid_columns: frame.column_valid.iter().filter(|v| **v).count(),
        missing_packets: frame
            .expected_packets
            .saturating_sub(frame.packets_received) as u32,
    };
    destagger(shifts, w, &frame.range_mm, &mut scan.range_mm);
    destagger(shifts, w, &frame.signal, &mut scan.signal);
    destagger(shifts, w, &frame.reflectivity, &mut scan.reflectivity);
    destagger(shifts, w, &frame.near_ir, &mut scan.near_ir);
    destagger(shifts, w, sx, &mut scan.x);
    destagger(shifts, w, sy, &mut scan.y);
    destagger(shifts, w, sz, &mut scan.z);
    destagger(shifts, w, &t_stag, &mut scan.t_rel_ns);
    Some(scan)
}
