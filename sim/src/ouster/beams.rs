//! OS1 beam intrinsics for simulated units: altitude/azimuth tables with per-unit
//! calibration scatter, and the ray (origin, direction) of every pixel in the sensor frame.

use nalgebra::{Matrix3, Vector3};
use twinfuse_ouster::SensorInfo;

/// Altitude span of an OS1 Rev7 (degrees, first row up), as seen in real metadata.
pub const OS1_ALTITUDE_TOP_DEG: f64 = 21.0;
pub const OS1_ALTITUDE_BOTTOM_DEG: f64 = -22.0;
/// Azimuth offsets of the four laser columns on the OS1 die, repeating over rows.
pub const OS1_AZIMUTH_PATTERN_DEG: [f64; 4] = [4.2, 1.4, -1.4, -4.2];

/// Per-row angles of one simulated unit, degrees.
#[derive(Clone, Debug, PartialEq)]
pub struct BeamTable {
    pub altitude_deg: Vec<f64>,
    pub azimuth_deg: Vec<f64>,
    /// Firmware-style destagger shifts; computed from the *nominal* azimuths, as firmware
    /// does, so calibration scatter never changes them.
    pub nominal_azimuth_deg: Vec<f64>,
}

/// Angles are kept to 0.001 deg, as calibration files print them; such short decimals
/// also survive a JSON round trip bit-exactly (serde_json's default float parser is only
/// exact for them), so the decoder's rays equal the simulator's.
fn calibration_round(deg: f64) -> f64 {
    (deg * 1000.0).round() / 1000.0
}

/// Deterministic value in [-1, 1) from a unit serial and a row (SplitMix64 finaliser);
/// stands in for factory calibration scatter without consuming the noise RNG.
fn scatter(serial: u64, salt: u64, row: usize) -> f64 {
    let mut z = serial
        .wrapping_add(salt.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add((row as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

impl BeamTable {
    /// An OS1 with `rows` beams evenly spread over the Rev7 span, shifted by
    /// `altitude_offset_deg` (used to interleave two units), with calibration scatter of
    /// up to `scatter_deg` = [altitude, azimuth] seeded by the unit's serial.
    pub fn os1(rows: usize, altitude_offset_deg: f64, scatter_deg: [f64; 2], serial: u64) -> Self {
        let span = OS1_ALTITUDE_TOP_DEG - OS1_ALTITUDE_BOTTOM_DEG;
        let step = if rows > 1 {
            span / (rows - 1) as f64
        } else {
            0.0
        };
        let altitude_deg = (0..rows)
            .map(|r| {
                calibration_round(
                    OS1_ALTITUDE_TOP_DEG - step * r as f64
                        + altitude_offset_deg
                        + scatter_deg[0] * scatter(serial, 1, r),
                )
            })
            .collect();
        let nominal_azimuth_deg: Vec<f64> =
            (0..rows).map(|r| OS1_AZIMUTH_PATTERN_DEG[r % 4]).collect();
        let azimuth_deg = nominal_azimuth_deg
            .iter()
            .enumerate()
            .map(|(r, a)| calibration_round(a + scatter_deg[1] * scatter(serial, 2, r)))
            .collect();
        Self {
            altitude_deg,
            azimuth_deg,
            nominal_azimuth_deg,
        }
    }

    /// Vertical spacing between adjacent rows of the nominal table.
    pub fn os1_spacing_deg(rows: usize) -> f64 {
        (OS1_ALTITUDE_TOP_DEG - OS1_ALTITUDE_BOTTOM_DEG) / (rows.max(2) - 1) as f64
    }
}

/// Ray of each pixel (staggered layout, `[col * H + row]`) in the sensor frame, metres,
/// built from the metadata with exactly the decoder's XYZ model (ouster.md 6.1), so that
/// `origin + (range - n) * dir` is what the decoder computes from `range`.
#[derive(Clone, Debug)]
pub struct PixelRays {
    pub rows: usize,
    pub columns: usize,
    pub origin: Vec<Vector3<f64>>,
    pub dir: Vec<Vector3<f64>>,
    /// `n` of the XYZ model in metres: range = n + distance from `origin` along `dir`.
    pub range_offset_m: f64,
}

impl PixelRays {
    pub fn new(info: &SensorInfo) -> Self {
        let h = info.format.pixels_per_column;
        let w = info.format.columns_per_frame;
        let bl = &info.beam_to_lidar_transform;
        let (bx, bz) = (bl[3], bl[11]);
        let n = if bz != 0.0 { bx.hypot(bz) } else { bx };
        let m = &info.lidar_to_sensor_transform;
        let rot = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
        let trans = Vector3::new(m[3], m[7], m[11]);
        let mut origin = Vec::with_capacity(w * h);
        let mut dir = Vec::with_capacity(w * h);
        for v in 0..w {
            let theta_e = 2.0 * std::f64::consts::PI * (1.0 - v as f64 / w as f64);
            for u in 0..h {
                let az = info.beam_azimuth_angles.get(u).copied().unwrap_or(0.0);
                let alt = info.beam_altitude_angles.get(u).copied().unwrap_or(0.0);
                let theta_a = -2.0 * std::f64::consts::PI * az / 360.0;
                let phi = 2.0 * std::f64::consts::PI * alt / 360.0;
                let d = Vector3::new(
                    (theta_e + theta_a).cos() * phi.cos(),
                    (theta_e + theta_a).sin() * phi.cos(),
                    phi.sin(),
                );
                let beam_origin = Vector3::new(bx * theta_e.cos(), bx * theta_e.sin(), bz);
                origin.push((rot * beam_origin + trans) * 1e-3);
                dir.push((rot * d).normalize());
            }
        }
        Self {
            rows: h,
            columns: w,
            origin,
            dir,
            range_offset_m: n * 1e-3,
        }
    }

    #[inline]
    pub fn index(&self, row: usize, column: usize) -> usize {
        column * self.rows + row
    }
}
