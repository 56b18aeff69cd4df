//! twinfuse-spatial: the point-cloud algorithms of the spatiotemporal guarantee, pure
//! functions and small reusable types with no I/O except PCD files for maps, tests and tools.
//! The daemon's stages in `src/fuse` call them in this order per tick.
//!
//! # Layers
//!
//! 1. [`cloud`]: [`Point`] and [`IndexedCloud`] (points + kiddo KD-tree), shared by all below.
//! 2. [`voxel`]: [`VoxelGrid`] downsampling (centroid per voxel).
//! 3. [`basemap`]: [`BaseMapBuilder`] / [`BaseMap`] (its within-radius tests on a
//!    [`cellgrid::CellGrid`]) and [`DifferenceDetector`] (dynamic points of a fixed frame).
//!    [`ground`]: [`GroundGrid`] under the base map, so newly seen floor is not an object.
//! 4. [`cluster`]: [`EuclideanClustering`] of the dynamic points; [`identify`]:
//!    [`ProbeIdentifier`] picks the probe's cluster with the GNSS hint.
//! 5. [`covariance`] and [`gicp`]: [`GicpCloud`] (downsampled, in a [`cellgrid::CellGrid`]
//!    for its exact k-NN and correspondence searches, per-point covariances) and
//!    [`Gicp::register`], whose [`Registration`] carries the transform, its covariance,
//!    inliers, iterations, degeneracy and a [`PositionVerdict`].
//! 6. [`timeguard`]: [`TimeSettings::evaluate_with_body`] over fixed frames at offsets
//!    -k..+k, from mobile points and the probe's body ([`obox`]: [`OrientedBox`]).
//! 7. [`pcd`]: read and write PCD v0.7; [`synthetic`]: reproducible scenes for tests and
//!    benches.
//!
//! # Call order (one tick)
//!
//! ```text
//! grid.downsample(&fixed_frame, &mut fixed_ds);                       // reused buffers
//! detector.detect(&base_map, &fixed_ds, &mut dynamic_idx);
//! let (clusters, _) = clustering.cluster(&dynamic_points);
//! let probe = identifier.identify(&clusters, &dynamic_points, gnss_hint)?;  // candidate
//! // caller: initial alignment of the mobile cloud from `probe.position` and the AHRS
//! let target = GicpCloud::new(fixed_and_map_points, &prep)?;            // per fixed frame
//! let source = GicpCloud::new(mobile_points, &prep)?;
//! let reg = gicp.register(&target, &source, &initial);                  // reg.verdict
//! let time = time_settings.evaluate_with_body(&mobile, &fixed_window, Some(&body)); // verdict
//! ```

pub mod basemap;
pub mod cellgrid;
pub mod cloud;
pub mod cluster;
pub mod covariance;
pub mod degeneracy;
pub mod gicp;
pub mod ground;
pub mod identify;
pub mod obox;
pub mod pcd;
mod se3;
pub mod synthetic;
pub mod timeguard;
pub mod voxel;

pub use basemap::{BaseMap, BaseMapBuilder, DifferenceDetector, DifferenceStats};
pub use cloud::{IndexedCloud, Point};
pub use cluster::{Cluster, ClusterStats, EuclideanClustering};
pub use gicp::{Gicp, GicpCloud, GicpPrep, PositionReason, PositionVerdict, Registration};
pub use ground::GroundGrid;
pub use identify::{ExpectedSize, Identified, NotIdentified, ProbeIdentifier, Span};
pub use obox::OrientedBox;
pub use timeguard::{BodyFrame, BodyWindow, TimeGuarantee, TimeReason, TimeSettings, TimeVerdict};

pub use voxel::{VoxelGrid, VoxelStats};
