//! `FusedFrame`: what the processing loop emits after the organized merge of several
//! spinning LiDARs: one H_total x W matrix in the vehicle frame, with a mask telling
//! measured from filled pixels, every input's stamp and the frame's verdict.

use crate::scan::SensorId;
use crate::time::Stamp;

/// Per-pixel mask values.
pub mod mask {
    /// No return and not filled (the channel values are NaN).
    pub const EMPTY: u8 = 0;
    /// A measured return.
    pub const MEASURED: u8 = 1;
    /// Filled from neighbours by the NaN-fill stage.
    pub const FILLED: u8 = 2;
}

/// `source` value of a pixel whose sensor frame did not arrive.
pub const NO_SOURCE: u8 = u8::MAX;

/// One input scan's contribution to a fused frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FusedInput {
    pub sensor: SensorId,
    /// `None` when the sensor's frame did not arrive in time (rows marked missing).
    pub frame_id: Option<u32>,
    pub stamp: Option<Stamp>,
}

/// Whether the frame is whole, and how well its inputs agree in time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Verdict {
    /// Sensors whose rows are missing from this frame.
    pub missing_sensors: Vec<SensorId>,
    /// Largest difference between paired input stamps, nanoseconds.
    pub pair_error_ns: i64,
}

impl Verdict {
    pub fn is_complete(&self) -> bool {
        self.missing_sensors.is_empty()
    }
}

#[derive(Clone, Debug)]
pub struct FusedFrame {
    pub seq: u64,
    pub height: usize,
    pub width: usize,
    /// Reference time: the earliest input stamp.
    pub stamp: Stamp,
    /// Vehicle frame, metres; NaN where empty.
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
    /// Metres; NaN where empty.
    pub range_m: Vec<f32>,
    pub signal: Vec<f32>,
    pub reflectivity: Vec<f32>,
    pub near_ir: Vec<f32>,
    /// Pixel time relative to `stamp`, nanoseconds (0 where empty).
    pub t_rel_ns: Vec<u32>,
    /// Index into `inputs` of the sensor that owns the pixel's row, or [`NO_SOURCE`].
    pub source: Vec<u8>,
    /// See [`mask`].
    pub mask: Vec<u8>,
    pub inputs: Vec<FusedInput>,
    pub verdict: Verdict,
}

impl FusedFrame {
    /// A `height x width` frame with every pixel empty (NaN channels, no source).
    pub fn empty(height: usize, width: usize, stamp: Stamp) -> Self {
        let n = height * width;
        Self {
            seq: 0,
            height,
            width,
            stamp,
            x: vec![f32::NAN; n],
            y: vec![f32::NAN; n],
            z: vec![f32::NAN; n],
            range_m: vec![f32::NAN; n],
            signal: vec![f32::NAN; n],
            reflectivity: vec![f32::NAN; n],
            near_ir: vec![f32::NAN; n],
            t_rel_ns: vec![0; n],
            source: vec![NO_SOURCE; n],
            mask: vec![mask::EMPTY; n],
            inputs: Vec::new(),
            verdict: Verdict::default(),
        }
    }

    /// The seven f32 channels, in PCD field order (x y z range signal reflectivity near_ir).
    pub fn float_channels_mut(&mut self) -> [&mut Vec<f32>; 7] {
        [
            &mut self.x,
            &mut self.y,
            &mut self.z,
            &mut self.range_m,
            &mut self.signal,
            &mut self.reflectivity,
            &mut self.near_ir,
        ]
    }
}
