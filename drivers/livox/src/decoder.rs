//! Per-device data decoder: checks each datagram, decodes its stamp, appends its points to a
//! caller-owned [`PointBuffer`] with the span that times them (nominal or estimated interval) or
//! returns its IMU sample, and counts packets, types and every error in [`DecodeStats`].

use crate::data::imu::ImuSample;
use crate::data::kernel::append;
use crate::data::points::{PointBuffer, Spread};
use crate::data::time::{ClockKind, SensorTime};
use crate::data::{DataHeader, DataPacket, DataType, TimestampType};
use crate::device::{DeviceType, PointTiming};
use crate::error::PacketError;
use crate::timing::IntervalEstimator;

/// Where per-point times come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntervalSource {
    /// The product table's interval (what livox_ros_driver uses).
    Nominal,
    /// Measured from consecutive packet stamps once enough packets were seen; nominal before.
    Estimated,
}

/// One decoded datagram.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decoded {
    Points(PointPacket),
    Imu {
        header: DataHeader,
        time: SensorTime,
        sample: ImuSample,
    },
}

/// What a point packet added to the buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PointPacket {
    pub header: DataHeader,
    /// Time of the first sample.
    pub time: SensorTime,
    pub samples: usize,
    /// Index of the packet's first return in the buffer and how many it appended.
    pub first: usize,
    pub returns: usize,
    /// Sample interval the times were spread with, ps.
    pub interval_ps: u64,
    pub interval_estimated: bool,
}

/// Counts of decode errors by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ErrorCounts {
    pub truncated: u64,
    pub version: u64,
    pub unknown_data_type: u64,
    pub partial_sample: u64,
    pub sample_count: u64,
    pub utc_timestamp: u64,
    pub wrong_kind: u64,
}

impl ErrorCounts {
    pub fn total(&self) -> u64 {
        self.truncated
            + self.version
            + self.unknown_data_type
            + self.partial_sample
            + self.sample_count
            + self.utc_timestamp
            + self.wrong_kind
    }

    fn count(&mut self, e: &PacketError) {
        let c = match e {
            PacketError::Truncated { .. } => &mut self.truncated,
            PacketError::Version { .. } => &mut self.version,
            PacketError::UnknownDataType { .. } => &mut self.unknown_data_type,
            PacketError::PartialSample { .. } => &mut self.partial_sample,
            PacketError::SampleCount { .. } => &mut self.sample_count,
            PacketError::UtcTimestamp { .. } => &mut self.utc_timestamp,
            PacketError::WrongKind { .. } => &mut self.wrong_kind,
        };
        *c += 1;
    }
}

/// What the decoder has seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Datagrams decoded without error.
    pub packets: u64,
    pub returns: u64,
    /// Returns with x = y = z = 0 (or depth 0): "no return".
    pub empty_returns: u64,
    pub imu_samples: u64,
    /// Decoded packets per data type 0..=8.
    pub by_data_type: [u64; 9],
    /// Decoded packets per timestamp type 0..=4 (index 2 counts the reserved type).
    pub by_timestamp_type: [u64; 5],
    /// Timestamp types 2 and > 4 (decoded as raw ns, `ClockKind::Unknown`).
    pub unknown_timestamp_type: u64,
    /// Point packets with fewer samples than a full packet of their type.
    pub short_packets: u64,
    pub errors: ErrorCounts,
}

/// Decoder for the data stream of one device.
#[derive(Clone, Debug)]
pub struct PointDecoder {
    timing: PointTiming,
    source: IntervalSource,
    estimator: IntervalEstimator,
    stats: DecodeStats,
}

impl PointDecoder {
    /// Nominal timing of `device`; devices without a table entry (hub, unknown) get the
    /// 6-line 240 kHz timing, which every SDK 1 model with an IMU uses.
    pub fn new(device: DeviceType, source: IntervalSource) -> PointDecoder {
        let timing = PointTiming::nominal(device).unwrap_or(PointTiming::SIX_LINE);
        Self::with_timing(timing, source)
    }

    pub fn with_timing(timing: PointTiming, source: IntervalSource) -> PointDecoder {
        PointDecoder {
            timing,
            source,
            estimator: IntervalEstimator::new(timing.interval_ps),
            stats: DecodeStats::default(),
        }
    }

    pub fn stats(&self) -> &DecodeStats {
        &self.stats
    }

    pub fn timing(&self) -> PointTiming {
        self.timing
    }

    /// Current estimate of the sample interval, ps (whatever the configured source).
    pub fn estimated_interval_ps(&self) -> Option<u64> {
        self.estimator.interval_ps()
    }

    /// Decodes one datagram. Points are appended to `points`; on error nothing is appended
    /// and the error is counted.
    pub fn decode(
        &mut self,
        bytes: &[u8],
        points: &mut PointBuffer,
    ) -> Result<Decoded, PacketError> {
        let r = self.decode_inner(bytes, points);
        if let Err(e) = &r {
            self.stats.errors.count(e);
        }
        r
    }

    fn decode_inner(
        &mut self,
        bytes: &[u8],
        points: &mut PointBuffer,
    ) -> Result<Decoded, PacketError> {
        let packet = DataPacket::new_checked(bytes)?;
        let (layout, samples) = packet.check_samples()?;
        let header = packet.header();
        let time = SensorTime::decode(header.timestamp_type, header.timestamp_raw)?;
        self.count_header(&header, time);
        if header.data_type == DataType::Imu {
            self.stats.imu_samples += 1;
            return Ok(Decoded::Imu {
                header,
                time,
                sample: ImuSample::read(packet.payload()),
            });
        }
        self.estimator.observe(time, samples as u32);
        let (interval_ps, interval_estimated) = match self.source {
            IntervalSource::Estimated => self
                .estimator
                .interval_ps()
                .map_or((self.timing.interval_ps, false), |ps| (ps, true)),
            IntervalSource::Nominal => (self.timing.interval_ps, false),
        };
        let first = points.len();
        let spread = Spread {
            base_ns: time.ns,
            interval_ps,
            lines: self.timing.lines,
        };
        let empty = append(packet.payload(), &layout, spread, points);
        let returns = points.len() - first;
        if samples < layout.nominal_samples {
            self.stats.short_packets += 1;
        }
        self.stats.returns += returns as u64;
        self.stats.empty_returns += empty;
        Ok(Decoded::Points(PointPacket {
            header,
            time,
            samples,
            first,
            returns,
            interval_ps,
            interval_estimated,
        }))
    }

    fn count_header(&mut self, header: &DataHeader, time: SensorTime) {
        self.stats.packets += 1;
        if let Some(c) = self
            .stats
            .by_data_type
            .get_mut(usize::from(u8::from(header.data_type)))
        {
            *c += 1;
        }
        if let Some(c) = self
            .stats
            .by_timestamp_type
            .get_mut(usize::from(u8::from(header.timestamp_type)))
        {
            *c += 1;
        }
        if matches!(header.timestamp_type, TimestampType::Unknown(_))
            || matches!(time.clock, ClockKind::Unknown(_))
        {
            self.stats.unknown_timestamp_type += 1;
        }
    }
}
