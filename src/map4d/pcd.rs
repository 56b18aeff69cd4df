//! The 4D map's points as an unorganized binary PCD v0.7 that PCL and Open3D open.
//! Coordinates are F8: projected JPRCS values reach 1e5 m, where an f32 keeps only
//! centimetres. Times are seconds on TAI as F8 (sub-microsecond at today's epoch).

use super::{Layer, MapPoint};

const FIELDS: &str = "FIELDS x y z layer hits first_seen last_seen\n\
                      SIZE 8 8 8 1 4 8 8\n\
                      TYPE F F F U U F F\n\
                      COUNT 1 1 1 1 1 1 1\n";
const POINT_SIZE: usize = 3 * 8 + 1 + 4 + 2 * 8;

/// The whole file. `x y z` are east, north, up in the map frame; `layer` 0 static, 1 dynamic.
pub fn encode_pcd(points: &[MapPoint]) -> Vec<u8> {
    let header = format!(
        "# .PCD v0.7 - Point Cloud Data file format\n\
         # twinfuse 4D map: x=east y=north z=up (metres, map frame); layer 0=static 1=dynamic; times TAI s\n\
         VERSION 0.7\n{FIELDS}WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n",
        n = points.len()
    );
    let mut out = Vec::with_capacity(header.len() + points.len() * POINT_SIZE);
    out.extend_from_slice(header.as_bytes());
    for p in points {
        for v in p.position.iter() {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.push(match p.layer {
            Layer::Static => 0,
            Layer::Dynamic => 1,
        });
        out.extend_from_slice(&p.hits.to_le_bytes());
        for t in [p.first_seen, p.last_seen] {
            out.extend_from_slice(&(t.ns() as f64 * 1e-9).to_le_bytes());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map4d::VoxelKey;
    use crate::time::Timestamp;
    use nalgebra::Vector3;

    #[test]
    fn header_and_body_sizes_agree() {
        let p = MapPoint {
            position: Vector3::new(-12_345.678, 98_765.432_1, 40.5),
            voxel: VoxelKey([0; 3]),
            layer: Layer::Dynamic,
            hits: 7,
            first_seen: Timestamp::from_ns(1_800_000_000_000_000_000),
            last_seen: Timestamp::from_ns(1_800_000_000_500_000_000),
        };
        let bytes = encode_pcd(&[p, p]);
        let text = String::from_utf8_lossy(&bytes);
        let body_at = text.find("DATA binary\n").unwrap() + "DATA binary\n".len();
        assert!(text.contains("POINTS 2\n"));
        assert_eq!(bytes.len() - body_at, 2 * POINT_SIZE);
        let y = f64::from_le_bytes(bytes[body_at + 8..body_at + 16].try_into().unwrap());
        assert_eq!(y, 98_765.432_1, "F8 keeps the projected coordinate exactly");
        assert_eq!(bytes[body_at + 24], 1);
    }
}
