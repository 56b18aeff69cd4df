//! The PNG top view written at the end of a run: the 4D map's voxels seen from above
//! (static grey, dynamic blue) and the probe's guaranteed LiDAR track in red, north up.

use std::io::BufWriter;
use std::path::Path;

use nalgebra::Vector3;

use crate::map4d::{Layer, MapPoint};

use super::record::OutputError;

/// The longest side of the image, pixels.
const MAX_SIDE_PX: f64 = 1600.0;
/// Finest ground resolution, metres per pixel.
const MIN_M_PER_PX: f64 = 0.02;

/// Renders `points` and `track` (map frame) into an RGB PNG at `path`.
pub fn write_top_view(
    path: &Path,
    points: &[MapPoint],
    track: &[Vector3<f64>],
) -> Result<(), OutputError> {
    let all = points
        .iter()
        .map(|p| p.position)
        .chain(track.iter().copied());
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in all {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    if !(lo[0].is_finite() && hi[0].is_finite()) {
        lo = [0.0; 2];
        hi = [1.0; 2];
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    let m_per_px = (span / MAX_SIDE_PX).max(MIN_M_PER_PX);
    let w = ((hi[0] - lo[0]) / m_per_px).ceil() as usize + 1;
    let h = ((hi[1] - lo[1]) / m_per_px).ceil() as usize + 1;
    let mut rgb = vec![0u8; w * h * 3];
    let pixel = |p: &Vector3<f64>| -> Option<usize> {
        let x = ((p.x - lo[0]) / m_per_px).floor();
        let y = ((hi[1] - p.y) / m_per_px).floor();
        (x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h)
            .then(|| (y as usize * w + x as usize) * 3)
    };
    let mut put = |i: Option<usize>, c: [u8; 3]| {
        if let Some(px) = i.and_then(|i| rgb.get_mut(i..i + 3)) {
            px.copy_from_slice(&c);
        }
    };
    for p in points.iter().filter(|p| p.layer == Layer::Static) {
        put(pixel(&p.position), [170, 170, 170]);
    }
    for p in points.iter().filter(|p| p.layer == Layer::Dynamic) {
        put(pixel(&p.position), [60, 110, 255]);
    }
    let r = 2.0 * m_per_px;
    for t in track {
        for dx in [-r, 0.0, r] {
            for dy in [-r, 0.0, r] {
                put(pixel(&(t + Vector3::new(dx, dy, 0.0))), [255, 40, 40]);
            }
        }
    }
    let file = std::fs::File::create(path).map_err(|e| OutputError::new(path, e))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), w as u32, h as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let io = |e: png::EncodingError| OutputError::new(path, std::io::Error::other(e));
    let mut writer = enc.write_header().map_err(io)?;
    writer.write_image_data(&rgb).map_err(io)?;
    writer.finish().map_err(io)
}
