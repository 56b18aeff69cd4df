//! `Scan`: one organized, destaggered frame of a spinning LiDAR, structure of arrays,
//! row-major (index = row * width + col), with its stamp and per-pixel times.
//! It is what frame assembly hands to the fusion stages and to the sinks.

use crate::time::Stamp;

/// Index of a configured sensor (position in the config's sensor list).
pub type SensorId = u16;

#[derive(Clone, Debug)]
pub struct Scan {
    pub sensor: SensorId,
    pub frame_id: u32,
    pub height: usize,
    pub width: usize,
    /// Frame time: the earliest valid column's time.
    pub stamp: Stamp,
    /// Beam elevation of each row in the sensor frame, degrees (from metadata).
    pub beam_altitude_deg: Vec<f32>,
    /// Range in millimetres; 0 = no return (also for pixels of missing columns).
    pub range_mm: Vec<u32>,
    pub signal: Vec<u16>,
    pub reflectivity: Vec<u16>,
    pub near_ir: Vec<u16>,
    /// Cartesian point in the sensor frame, metres; NaN where there is no return.
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
    /// Time of each pixel's column relative to `stamp`, nanoseconds.
    pub t_rel_ns: Vec<u32>,
    /// Columns that arrived with a valid status (staggered count, out of `width`).
    pub valid_columns: usize,
    /// Packets expected for the column window that never arrived.
    pub missing_packets: u32,
}

impl Scan {
    pub fn len(&self) -> usize {
        self.height * self.width
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
