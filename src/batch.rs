//! `PointBatch`: one unorganized frame of a non-repetitive LiDAR (Livox), structure of
//! arrays in the vehicle frame, every point with its own time relative to the frame stamp.
//! It is what Livox frame gathering hands to the fusion stages and to the sinks.

use crate::scan::SensorId;
use crate::time::Stamp;

#[derive(Clone, Debug, PartialEq)]
pub struct PointBatch {
    pub sensor: SensorId,
    /// Frame number of this sensor, counting from 0.
    pub seq: u64,
    /// Frame start on the common timebase: a multiple of `period_ns`, so frames of several
    /// devices with the same period cover the same interval.
    pub stamp: Stamp,
    pub period_ns: i64,
    /// Point in the vehicle frame (extrinsic applied), metres.
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
    pub reflectivity: Vec<u8>,
    /// Livox tag byte (return number bits 5:4, noise confidence bits 3:0).
    pub tag: Vec<u8>,
    /// Index of the return inside its sample (dual/triple return).
    pub echo: Vec<u8>,
    pub line: Vec<u8>,
    /// Time of the point after `stamp`, ns (always below `period_ns`).
    pub t_rel_ns: Vec<u32>,
    /// Raw sensor time of the first and last point (device clock, for reports).
    pub first_sensor_ns: u64,
    pub last_sensor_ns: u64,
}

impl PointBatch {
    /// An empty frame of `sensor` starting at `stamp`.
    pub fn new(sensor: SensorId, seq: u64, stamp: Stamp, period_ns: i64) -> Self {
        Self {
            sensor,
            seq,
            stamp,
            period_ns,
            x: Vec::new(),
            y: Vec::new(),
            z: Vec::new(),
            reflectivity: Vec::new(),
            tag: Vec::new(),
            echo: Vec::new(),
            line: Vec::new(),
            t_rel_ns: Vec::new(),
            first_sensor_ns: 0,
            last_sensor_ns: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.reflectivity.clear();
        self.tag.clear();
        self.echo.clear();
        self.line.clear();
        self.t_rel_ns.clear();
    }
}
