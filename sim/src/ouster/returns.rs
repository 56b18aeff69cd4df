//! What a lidar pixel reports for a cast ray: noisy quantised range, dropouts, and
//! plausible reflectivity / signal / near-IR photon counts.

use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Measurement model of one lidar's returns.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReturnModel {
    /// One-sigma range noise. Default 0.01 m: the OS1 Rev7 datasheet gives a range
    /// precision of about +-1 cm (1 sigma) for street distances (1-30 m) on lambertian
    /// targets, which covers the 0.7 cm it quotes at short range.
    pub range_sigma_m: f64,
    /// Probability that a pixel with a surface in range reports no return.
    pub dropout_probability: f64,
    /// Returns beyond this (sky, far ends of the street) read range 0.
    pub max_range_m: f64,
    /// Returns closer than this read range 0 (the OS1's blind zone).
    pub min_range_m: f64,
    /// Signal photons of a reflectivity-255 surface at 10 m; falls with range^2.
    pub signal_at_10m: f64,
    /// Ambient near-IR photons (daylight); returned with shot noise on every pixel.
    pub ambient_near_ir: f64,
}

impl Default for ReturnModel {
    fn default() -> Self {
        Self {
            range_sigma_m: 0.01,
            dropout_probability: 0.002,
            max_range_m: 120.0,
            min_range_m: 0.5,
            signal_at_10m: 1000.0,
            ambient_near_ir: 200.0,
        }
    }
}

impl ReturnModel {
    /// Noise-free: exact ranges (still mm-quantised by the packet), no dropouts.
    pub fn noiseless() -> Self {
        Self {
            range_sigma_m: 0.0,
            dropout_probability: 0.0,
            ..Self::default()
        }
    }

    /// Whether a true range (metres, Ouster convention) can produce a return at all.
    pub fn in_range(&self, range_m: f64) -> bool {
        range_m >= self.min_range_m && range_m <= self.max_range_m
    }
}

/// One pixel's values before they are written into a packet.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PixelValues {
    pub range_mm: u32,
    pub reflectivity: u16,
    pub signal: u16,
    pub near_ir: u16,
}

/// Shot noise approximated as Gaussian with variance = mean (counts are >> 1 here).
fn photons(mean: f64, standard_normal: f64) -> u16 {
    let mean = mean.max(0.0);
    (mean + mean.sqrt() * standard_normal)
        .round()
        .clamp(0.0, f64::from(u16::MAX)) as u16
}

/// Turns a true range (`None` = nothing hit) and the surface reflectivity into a pixel.
/// Always draws the same four random values, so a pixel's noise never depends on whether
/// its neighbours returned.
pub fn pixel(
    model: &ReturnModel,
    true_range_m: Option<f64>,
    reflectivity: u8,
    rng: &mut impl Rng,
) -> PixelValues {
    let range_noise: f64 = rng.sample(StandardNormal);
    let drop_draw: f64 = rng.random();
    let signal_noise: f64 = rng.sample(StandardNormal);
    let nir_noise: f64 = rng.sample(StandardNormal);
    let ambient = model.ambient_near_ir;
    match true_range_m {
        Some(r) if model.in_range(r) && drop_draw >= model.dropout_probability => {
            let measured = r + range_noise * model.range_sigma_m;
            let range_mm = (measured * 1000.0).round().max(1.0) as u32;
            let refl = f64::from(reflectivity) / 255.0;
            let signal_mean = model.signal_at_10m * refl.max(0.02) * (10.0 / r).powi(2);
            PixelValues {
                range_mm,
                reflectivity: u16::from(reflectivity),
                signal: photons(signal_mean, signal_noise).max(1),
                near_ir: photons(ambient * (0.5 + refl), nir_noise),
            }
        }
        _ => PixelValues {
            range_mm: 0,
            reflectivity: 0,
            signal: 0,
            near_ir: photons(ambient * 0.3, nir_noise),
        },
    }
}
