//! Gathers a Livox device's points into unorganized frames of a fixed period by point time
//! on the common timebase. Frame boundaries are multiples of the period, so two devices
//! with the same period cut their streams at the same instants. Points are moved into the
//! vehicle frame by the sensor's extrinsic on the way in.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Matrix3, Vector3};
use twinfuse_livox::{PointBuffer, Span};

use crate::batch::PointBatch;
use crate::scan::SensorId;
use crate::time::{Stamp, Timestamp};

/// Counters of the gatherer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct FrameStats {
    pub frames: u64,
    pub points: u64,
    /// "No return" samples (x = y = z = 0), not put into frames.
    pub empty_returns: u64,
    /// Points older than the frame being gathered (clock stepped back), dropped.
    pub late_points: u64,
    /// Points appended without the span that times them (never from the decoder), dropped.
    pub untimed_points: u64,
}

/// One packet's points as the gatherer takes them.
pub struct PacketPoints<'a> {
    pub buf: &'a PointBuffer,
    pub range: core::ops::Range<usize>,
    /// The packet time on the sensor clock and on the common timebase.
    pub packet_sensor_ns: u64,
    pub packet_stamp: Stamp,
}

pub struct FrameGatherer {
    sensor: SensorId,
    period_ns: i64,
    rotation: Matrix3<f32>,
    translation: Vector3<f32>,
    current: Option<(i64, PointBatch)>,
    done: VecDeque<PointBatch>,
    seq: u64,
    /// Size of the last finished frame: the next one reserves as much.
    last_len: usize,
    stats: FrameStats,
}

impl FrameGatherer {
    pub fn new(sensor: SensorId, period_ns: i64, vehicle_t_sensor: &Isometry3<f64>) -> Self {
        let r = vehicle_t_sensor.rotation.to_rotation_matrix();
        Self {
            sensor,
            period_ns: period_ns.max(1),
            rotation: r.matrix().cast::<f32>(),
            translation: vehicle_t_sensor.translation.vector.cast::<f32>(),
            current: None,
            done: VecDeque::new(),
            seq: 0,
            last_len: 0,
            stats: FrameStats::default(),
        }
    }

    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    pub fn period_ns(&self) -> i64 {
        self.period_ns
    }

    /// Adds one packet's points; frames the points have moved past are finished.
    pub fn push(&mut self, p: &PacketPoints<'_>) {
        let b = p.buf;
        let base = p.packet_stamp.t.ns();
        let end = p.range.end.min(b.len());
        let (rotation, translation) = (self.rotation, self.translation);
        // Echo, line and time come from the packet's span, looked up once per packet.
        let mut span = None;
        for i in p.range.start..end {
            let (x, y, z) = (b.x_mm[i], b.y_mm[i], b.z_mm[i]);
            if x == 0.0 && y == 0.0 && z == 0.0 {
                self.stats.empty_returns += 1;
                continue;
            }
            if !span.is_some_and(|s: Span| s.contains(i)) {
                span = b.span_of(i).copied();
            }
            let Some(span) = span else {
                self.stats.untimed_points += 1;
                continue;
            };
            let sensor_ns = span.time_ns(i);
            let t = base.saturating_add(sensor_ns.saturating_sub(p.packet_sensor_ns) as i64);
            let index = t.div_euclid(self.period_ns);
            let batch = match self.frame_for(index, p.packet_stamp) {
                Some(batch) => batch,
                None => {
                    self.stats.late_points += 1;
                    continue;
                }
            };
            let v = rotation * Vector3::new(x, y, z) * 1e-3 + translation;
            batch.x.push(v.x);
            batch.y.push(v.y);
            batch.z.push(v.z);
            batch.reflectivity.push(b.reflectivity[i]);
            batch.tag.push(b.tag[i]);
            batch.echo.push(span.echo(i));
            batch.line.push(span.line(i));
            let rel = t - batch.stamp.t.ns();
            batch.t_rel_ns.push(u32::try_from(rel).unwrap_or(u32::MAX));
            if batch.x.len() == 1 {
                batch.first_sensor_ns = sensor_ns;
            }
            batch.last_sensor_ns = sensor_ns;
            self.stats.points += 1;
        }
    }

    /// The frame of period `index`, starting a new one if time moved on; `None` for a point
    /// older than the frame being gathered.
    fn frame_for(&mut self, index: i64, like: Stamp) -> Option<&mut PointBatch> {
        let current = self.current.as_ref().map(|(i, _)| *i);
        match current {
            Some(i) if index < i => return None,
            Some(i) if index == i => {}
            _ => {
                self.finish_current();
                let start = Stamp::new(
                    Timestamp::from_ns(index.saturating_mul(self.period_ns)),
                    like.sigma_ns,
                    like.source,
                );
                let mut batch = PointBatch::new(self.sensor, self.seq, start, self.period_ns);
                self.seq += 1;
                reserve(&mut batch, self.last_len);
                self.current = Some((index, batch));
            }
        }
        self.current.as_mut().map(|(_, b)| b)
    }

    fn finish_current(&mut self) {
        if let Some((_, batch)) = self.current.take() {
            self.last_len = batch.len();
            self.stats.frames += 1;
            self.done.push_back(batch);
        }
    }

    pub fn pop(&mut self) -> Option<PointBatch> {
        self.done.pop_front()
    }

    /// End of input: the frame in progress is finished as it is.
    pub fn flush(&mut self) {
        self.finish_current();
    }
}

fn reserve(b: &mut PointBatch, n: usize) {
    b.x.reserve(n);
    b.y.reserve(n);
    b.z.reserve(n);
    b.reflectivity.reserve(n);
    b.tag.reserve(n);
    b.echo.reserve(n);
    b.line.reserve(n);
    b.t_rel_ns.reserve(n);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::ClockSource;

    fn packet(buf: &mut PointBuffer, t0: u64, n: usize) {
        buf.push_span(n, t0, 1_000_000_000, 1, 6);
        for k in 0..n {
            buf.x_mm.push(if k == 0 { 0.0 } else { 1000.0 });
            buf.y_mm.push(0.0);
            buf.z_mm.push(if k == 0 { 0.0 } else { 500.0 });
            buf.reflectivity.push(k as u8);
            buf.tag.push(0x10);
        }
    }

    #[test]
    fn frames_cut_at_period_multiples_in_vehicle_frame() {
        let ext = crate::config::Extrinsic {
            xyz: [1.0, 2.0, 3.0],
            rpy_deg: [0.0, 0.0, 90.0],
        };
        let mut g = FrameGatherer::new(3, 10_000_000, &ext.vehicle_t_sensor());
        let mut buf = PointBuffer::new();
        // 25 points 1 ms apart from t = 5 ms: frames [0, 10), [10, 20), [20, 30) ms.
        packet(&mut buf, 5_000_000, 25);
        let stamp = Stamp::new(Timestamp::from_ns(5_000_000), 7, ClockSource::Ptp);
        g.push(&PacketPoints {
            buf: &buf,
            range: 0..25,
            packet_sensor_ns: 5_000_000,
            packet_stamp: stamp,
        });
        let a = g.pop().unwrap();
        let b = g.pop().unwrap();
        assert!(g.pop().is_none());
        assert_eq!((a.seq, a.stamp.t.ns(), a.len()), (0, 0, 4)); // 5 ms (empty) .. 9 ms
        assert_eq!((b.stamp.t.ns(), b.len()), (10_000_000, 10));
        assert_eq!(b.t_rel_ns[0], 0);
        assert_eq!(b.t_rel_ns[9], 9_000_000);
        assert_eq!((a.stamp.sigma_ns, a.stamp.source), (7, ClockSource::Ptp));
        // Yaw 90 deg: sensor x (1 m) becomes vehicle y.
        assert!((a.x[0] - 1.0).abs() < 1e-5 && (a.y[0] - 3.0).abs() < 1e-5);
        assert!((a.z[0] - 3.5).abs() < 1e-5);
        assert_eq!(g.stats().empty_returns, 1);
        assert!(g.pop().is_none());
        g.flush();
        assert_eq!(g.pop().unwrap().len(), 10);
        // A point from before the frame in progress is late.
        buf.clear();
        packet(&mut buf, 40_000_000, 3);
        let s = Stamp::new(Timestamp::from_ns(40_000_000), 7, ClockSource::Ptp);
        g.push(&PacketPoints {
            buf: &buf,
            range: 0..3,
            packet_sensor_ns: 40_000_000,
            packet_stamp: s,
        });
        let s = Stamp::new(Timestamp::from_ns(1_000_000), 7, ClockSource::Ptp);
        g.push(&PacketPoints {
            buf: &buf,
            range: 1..3,
            packet_sensor_ns: 40_000_000,
            packet_stamp: s,
        });
        assert_eq!(g.stats().late_points, 2);
    }
}
