//! Probe-vehicle identification: among the dynamic clusters, the one within a gate of the
//! position hint (the GNSS fix with the lever arm applied by the caller) whose oriented size
//! fits the vehicle's. Its centroid is the candidate; the hint only selects, and is never
//! returned, so a wrong fix gives "not identified", not a made-up position. A body the
//! clustering split in parts (sparse far from the scanner) is taken whole when the parts
//! together still have the vehicle's size.

use thiserror::Error;

use crate::cloud::Point;
use crate::cluster::{Cluster, summarise};

/// An inclusive range of metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    pub min: f32,
    pub max: f32,
}

impl Span {
    fn contains(&self, v: f32) -> bool {
        v >= self.min && v <= self.max
    }
}

/// The size a cluster of the probe must have, as seen by the fixed scanner: the horizontal
/// extent along its principal axis (length), across it (width), and the vertical extent.
/// Lower bounds allow for the sides the scanner does not see.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExpectedSize {
    pub length: Span,
    pub width: Span,
    pub height: Span,
}

/// The identification step's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeIdentifier {
    /// Largest horizontal distance (metres) from the hint to a cluster's centroid.
    pub gate: f32,
    pub size: ExpectedSize,
}

/// The identified probe.
#[derive(Clone, Debug, PartialEq)]
pub struct Identified {
    /// Indices into the clusters given to [`ProbeIdentifier::identify`] of the probe's parts,
    /// ascending (one, unless the clustering split the body).
    pub parts: Vec<usize>,
    /// The probe's points: the part, or the union of the parts.
    pub body: Cluster,
    /// The probe position candidate: the body's centroid.
    pub position: [f64; 3],
    /// Horizontal distance from the hint to the candidate.
    pub distance_to_hint: f64,
    /// Oriented size of the cluster: length, width, height.
    pub size: [f32; 3],
}

/// Why no cluster was taken for the probe.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum NotIdentified {
    #[error("no dynamic cluster in this frame")]
    NoClusters,
    #[error("no cluster within {gate} m of the hint (nearest at {nearest:.2} m)")]
    NoneWithinGate { gate: f32, nearest: f64 },
    #[error(
        "{within_gate} cluster(s) within the gate, none of the probe's size (nearest {:.2} x {:.2} x {:.2} m)",
        nearest_size[0], nearest_size[1], nearest_size[2]
    )]
    NoneOfExpectedSize {
        within_gate: usize,
        /// Length, width, height of the in-gate cluster nearest the hint.
        nearest_size: [f32; 3],
    },
    #[error(
        "{candidates} clusters within the gate have the probe's size, and together they are \
         larger than it"
    )]
    Ambiguous { candidates: usize },
}

impl ProbeIdentifier {
    /// The one cluster consistent with `hint` and the expected size.
    pub fn identify(
        &self,
        clusters: &[Cluster],
        points: &[Point],
        hint: [f64; 3],
    ) -> Result<Identified, NotIdentified> {
        if clusters.is_empty() {
            return Err(NotIdentified::NoClusters);
        }
        let mut nearest = f64::INFINITY;
        let mut within_gate = 0;
        // Index and oriented size of each cluster of the probe's size.
        let mut candidates: Vec<(usize, [f32; 3])> = Vec::new();
        let mut nearest_in_gate = (f64::INFINITY, [0f32; 3]);
        for (i, c) in clusters.iter().enumerate() {
            let d = (c.centroid[0] - hint[0]).hypot(c.centroid[1] - hint[1]);
            nearest = nearest.min(d);
            if d > f64::from(self.gate) {
                continue;
            }
            within_gate += 1;
            let size = oriented_size(c, points);
            if d < nearest_in_gate.0 {
                nearest_in_gate = (d, size);
            }
            if self.fits(size) {
                candidates.push((i, size));
            }
        }
        match candidates.as_slice() {
            [] if within_gate == 0 => Err(NotIdentified::NoneWithinGate {
                gate: self.gate,
                nearest,
            }),
            [] => Err(NotIdentified::NoneOfExpectedSize {
                within_gate,
                nearest_size: nearest_in_gate.1,
            }),
            &[(i, size)] => Ok(identified(vec![i], clusters[i].clone(), size, hint)),
            parts => {
                let ambiguous = NotIdentified::Ambiguous {
                    candidates: parts.len(),
                };
                let mut indices: Vec<u32> = parts
                    .iter()
                    .flat_map(|&(i, _)| clusters[i].indices.iter().copied())
                    .collect();
                indices.sort_unstable();
                let body = summarise(points, indices).ok_or(ambiguous)?;
                let size = oriented_size(&body, points);
                if !self.fits(size) {
                    return Err(ambiguous);
                }
                let parts = parts.iter().map(|&(i, _)| i).collect();
                Ok(identified(parts, body, size, hint))
            }
        }
    }

    fn fits(&self, size: [f32; 3]) -> bool {
        self.size.length.contains(size[0])
            && self.size.width.contains(size[1])
            && self.size.height.contains(size[2])
    }
}

fn identified(parts: Vec<usize>, body: Cluster, size: [f32; 3], hint: [f64; 3]) -> Identified {
    let c = body.centroid;
    Identified {
        parts,
        position: c,
        distance_to_hint: (c[0] - hint[0]).hypot(c[1] - hint[1]),
        size,
        body,
    }
}

/// Length and width along and across the principal horizontal axis (from the 2x2 covariance
/// of x, y), so a vehicle at any heading measures its own size, not its bounding box's.
pub fn oriented_size(c: &Cluster, points: &[Point]) -> [f32; 3] {
    let (cx, cy) = (c.centroid[0], c.centroid[1]);
    let (mut sxx, mut sxy, mut syy) = (0f64, 0f64, 0f64);
    for &i in &c.indices {
        let Some(p) = points.get(i as usize) else {
            continue;
        };
        let (dx, dy) = (f64::from(p[0]) - cx, f64::from(p[1]) - cy);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (s, co) = angle.sin_cos();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &i in &c.indices {
        let Some(p) = points.get(i as usize) else {
            continue;
        };
        let (dx, dy) = (f64::from(p[0]) - cx, f64::from(p[1]) - cy);
        let along = dx * co + dy * s;
        let across = -dx * s + dy * co;
        lo = [lo[0].min(along), lo[1].min(across)];
        hi = [hi[0].max(along), hi[1].max(across)];
    }
    [
        (hi[0] - lo[0]).max(0.0) as f32,
        (hi[1] - lo[1]).max(0.0) as f32,
        c.max[2] - c.min[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::EuclideanClustering;

    /// A car-sized box surface (4.4 x 1.8 x 1.5 m) sampled every 10 cm, at `centre`, rotated
    /// by `yaw` about z.
    fn car(centre: [f32; 2], yaw: f32) -> Vec<Point> {
        let (s, c) = yaw.sin_cos();
        let mut v = Vec::new();
        for i in 0..=44 {
            for j in 0..=18 {
                for k in 0..=15 {
                    let on_face = i == 0 || i == 44 || j == 0 || j == 18 || k == 15;
                    if !on_face {
                        continue;
                    }
                    let (x, y) = (i as f32 * 0.1 - 2.2, j as f32 * 0.1 - 0.9);
                    v.push([
                        centre[0] + c * x - s * y,
                        centre[1] + s * x + c * y,
                        0.2 + k as f32 * 0.1,
                    ]);
                }
            }
        }
        v
    }

    fn person(at: [f32; 2]) -> Vec<Point> {
        (0..170)
            .map(|k| [at[0], at[1] + (k % 4) as f32 * 0.1, k as f32 * 0.01])
            .collect()
    }

    fn identifier() -> ProbeIdentifier {
        ProbeIdentifier {
            gate: 3.0,
            size: ExpectedSize {
                length: Span { min: 2.0, max: 5.5 },
                width: Span { min: 0.5, max: 2.5 },
                height: Span { min: 0.8, max: 2.2 },
            },
        }
    }

    fn clusters(points: &[Point]) -> Vec<Cluster> {
        EuclideanClustering {
            tolerance: 0.3,
            min_size: 10,
            max_size: 100_000,
        }
        .cluster(points)
        .0
    }

    #[test]
    fn the_car_near_the_hint_is_identified_by_its_centroid_not_the_hint() {
        let mut pts = car([10.0, 5.0], 0.7);
        pts.extend(person([11.0, 8.0])); // within the gate, too small
        pts.extend(car([30.0, 5.0], 0.0)); // right size, far from the hint
        let cl = clusters(&pts);
        assert_eq!(cl.len(), 3);
        let hint = [11.2, 5.9, 1.0]; // 1.5 m off, as a float fix could be
        let id = identifier().identify(&cl, &pts, hint).unwrap();
        assert!((id.position[0] - 10.0).abs() < 0.05 && (id.position[1] - 5.0).abs() < 0.05);
        assert!((id.size[0] - 4.4).abs() < 0.05, "{:?}", id.size);
        assert!((id.size[1] - 1.8).abs() < 0.05, "{:?}", id.size);
        assert!((id.distance_to_hint - 1.5).abs() < 0.05);
    }

    #[test]
    fn no_consistent_cluster_says_why() {
        let pts = person([0.0, 0.0]);
        let cl = clusters(&pts);
        let id = identifier();
        match id.identify(&cl, &pts, [0.5, 0.0, 0.0]) {
            Err(NotIdentified::NoneOfExpectedSize {
                within_gate: 1,
                nearest_size,
            }) => assert!(
                nearest_size[2] > 1.0 && nearest_size[0] < 1.0,
                "{nearest_size:?}"
            ),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            id.identify(&cl, &pts, [50.0, 0.0, 0.0]),
            Err(NotIdentified::NoneWithinGate { .. })
        ));
        assert_eq!(
            id.identify(&[], &pts, [0.0; 3]),
            Err(NotIdentified::NoClusters)
        );
        let mut two = car([0.0, 0.0], 0.0);
        two.extend(car([0.0, 3.0], 0.0));
        let cl = clusters(&two);
        assert_eq!(
            id.identify(&cl, &two, [0.0, 1.5, 0.0]),
            Err(NotIdentified::Ambiguous { candidates: 2 })
        );
    }

    #[test]
    fn a_body_split_in_two_is_identified_whole() {
        // The car's points with a 0.5 m gap across its middle: two clusters, each of the
        // probe's size by the lower bounds, together the car.
        let pts: Vec<Point> = car([10.0, 5.0], 0.0)
            .into_iter()
            .filter(|p| (p[0] - 10.0).abs() > 0.25)
            .collect();
        let cl = clusters(&pts);
        assert_eq!(cl.len(), 2);
        // Each half is 1.9 m long: a face-on body's length bound admits it.
        let mut identifier = identifier();
        identifier.size.length.min = 1.5;
        let id = identifier.identify(&cl, &pts, [10.5, 5.5, 1.0]).unwrap();
        assert_eq!(id.parts, vec![0, 1]);
        assert_eq!(id.body.len(), pts.len());
        assert!((id.position[0] - 10.0).abs() < 0.05 && (id.position[1] - 5.0).abs() < 0.05);
        assert!((id.size[0] - 4.4).abs() < 0.05, "{:?}", id.size);
        assert!((id.distance_to_hint - 0.5f64.hypot(0.5)).abs() < 0.05);
    }
}
