//! The stage's settings resolved from `[roadside]`: the map frame and site origin, the fixed
//! scanner's georeference, and the spatial crate's parameter structs, checked once at start
//! so a tick never meets a bad value.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use twinfuse_geo::{GeoError, Geodetic, JprcsZone, LocalEnu, MapFrame};
use twinfuse_spatial::{
    DifferenceDetector, EuclideanClustering, ExpectedSize, Gicp, GicpPrep, ProbeIdentifier, Span,
    TimeSettings,
};

use crate::config::{MapFrameConfig, RoadsideConfig};
use crate::map4d::MapConfig;

#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("roadside.{key}: {source}")]
    Geo {
        key: &'static str,
        #[source]
        source: GeoError,
    },
    #[error("roadside.{key}: {message}")]
    Invalid { key: &'static str, message: String },
}

/// Where map coordinates are and how the stage's f32 clouds relate to them.
#[derive(Clone, Debug)]
pub struct Site {
    pub frame: MapFrame,
    /// Map-frame coordinates (east, north, up) of the site origin; clouds hold map - origin.
    pub origin: Vector3<f64>,
}

impl Site {
    pub fn new(cfg: &RoadsideConfig) -> Result<Self, SetupError> {
        let frame = match cfg.map_frame {
            MapFrameConfig::Jprcs { jprcs_zone } => MapFrame::Jprcs(
                JprcsZone::new(jprcs_zone).map_err(|source| SetupError::Geo {
                    key: "map_frame.jprcs_zone",
                    source,
                })?,
            ),
            MapFrameConfig::Enu {
                enu_origin: [la, lo, h],
            } => MapFrame::Enu(LocalEnu::new(Geodetic::new(la, lo, h)).map_err(|source| {
                SetupError::Geo {
                    key: "map_frame.enu_origin",
                    source,
                }
            })?),
        };
        let p = &cfg.fixed_pose;
        let (g, key) = match cfg.site_origin {
            Some([la, lo, h]) => (Geodetic::new(la, lo, h), "site_origin"),
            None => (Geodetic::new(p.lat_deg, p.lon_deg, p.h_m), "fixed_pose"),
        };
        let origin = frame
            .to_map(g)
            .map_err(|source| SetupError::Geo { key, source })?;
        Ok(Self { frame, origin })
    }

    /// A geodetic position in site-local map coordinates.
    pub fn local(&self, g: Geodetic) -> Result<Vector3<f64>, GeoError> {
        Ok(self.frame.to_map(g)? - self.origin)
    }

    /// Site-local coordinates back to geodetic.
    pub fn geodetic(&self, local: &Vector3<f64>) -> Result<Geodetic, GeoError> {
        self.frame.from_map(local + self.origin)
    }

    /// The map-frame yaw (rad, counter-clockwise from map east) of a local-ENU yaw at `g`:
    /// through the heading, so the JPRCS meridian convergence is accounted for.
    pub fn map_yaw_from_enu_yaw(&self, g: Geodetic, enu_yaw_rad: f64) -> Result<f64, GeoError> {
        self.frame
            .yaw_from_heading(g, 90.0 - enu_yaw_rad.to_degrees())
    }
}

/// Everything the stage's steps need, resolved.
#[derive(Clone, Debug)]
pub struct StageSettings {
    pub site: Site,
    /// Site-local map <- fixed scanner (its batches are in its own frame, extrinsic applied).
    pub map_t_fixed: Isometry3<f64>,
    /// Vehicle <- probe LiDAR (the probe sensor's extrinsic).
    pub vehicle_t_lidar: Isometry3<f64>,
    pub voxel_m: f32,
    pub base_map_min_fraction: f32,
    pub detector: DifferenceDetector,
    pub clustering: EuclideanClustering,
    pub identifier: ProbeIdentifier,
    pub body_centre: Vector3<f64>,
    /// The probe body's length, width and height (metres): the box of the time guarantee,
    /// centred at `body_centre` in the vehicle frame; its footprint places the body from the
    /// faces seen.
    pub vehicle_size_m: [f64; 3],
    pub max_range_m: f32,
    /// Dynamic points this close above the ground are not clustered (0: all are).
    pub ground_clearance_m: f32,
    /// Sigma of the fixed scanner's across-track view of the body in the registration (0:
    /// not used).
    pub body_across_sigma_m: f64,
    /// Largest horizontal move of the vehicle by the registration from the initial
    /// alignment for a position guarantee.
    pub max_shift_m: f64,
    /// A weak roll or pitch at least this (relative eigenvalue) is judged with the height
    /// held from the fixed view instead of refused.
    pub weak_tilt_min_relative_eigenvalue: f64,
    /// Fewer source points (after the G-ICP leaf) are not registered.
    pub min_source_points: usize,
    /// Largest stated position sigma (any axis) of a position guarantee.
    pub max_position_sigma_m: f64,
    /// Added in quadrature to each axis of the registration's position sigma.
    pub position_sigma_floor_m: f64,
    /// Added in quadrature to each axis of the registration's rotation sigma (degrees).
    pub rotation_sigma_floor_deg: f64,
    /// Sigma of the roof's height seen by the fixed scanner, when it stands in for the
    /// registration's height (0: never).
    pub body_top_sigma_m: f64,
    /// Height of the roof above the vehicle reference (body centre + half the height).
    pub vehicle_top_m: f64,
    /// Sigma of the vehicle's height from the floor its wheels stand on, when it stands in
    /// for the registration's height and the roof was not seen (0: never).
    pub ground_contact_sigma_m: f64,
    /// Height of the body box's bottom, where the wheels touch the floor, in the vehicle
    /// frame (body centre - half the height).
    pub vehicle_bottom_m: f64,
    /// Mobile points farther than this from the base map are not registered (0: all are).
    pub coverage_m: f32,
    /// A mobile point within this of a dynamic fixed point, and not within
    /// `dynamic_radius_m` of the base map, is on another moving object.
    pub clean_radius_m: f32,
    pub dynamic_radius_m: f32,
    pub gicp: Gicp,
    pub source_prep: GicpPrep,
    pub target_prep: GicpPrep,
    /// Interpolate the target to the source's leaf where it is sparser.
    pub interpolate_target: bool,
    pub time: TimeSettings,
    pub time_k: u32,
    pub time_sigma_floor_ns: f64,
    pub time_position_sigma_m: f64,
    pub mobile_clock_sigma_ns: i64,
    pub map: MapConfig,
    /// Largest |nav time - mobile stamp| for a fix or attitude to be used.
    pub nav_max_age_ns: i64,
}

fn span(size: f32, min_fraction: f32, margin: f32) -> Span {
    Span {
        min: size * min_fraction,
        max: size + margin,
    }
}

impl StageSettings {
    pub fn new(
        cfg: &RoadsideConfig,
        vehicle_t_lidar: Isometry3<f64>,
        period_ns: i64,
    ) -> Result<Self, SetupError> {
        let site = Site::new(cfg)?;
        let p = &cfg.fixed_pose;
        let g = Geodetic::new(p.lat_deg, p.lon_deg, p.h_m);
        let geo = |source| SetupError::Geo {
            key: "fixed_pose",
            source,
        };
        let position = site.local(g).map_err(geo)?;
        let yaw = site.frame.yaw_from_heading(g, p.heading_deg).map_err(geo)?;
        let map_t_fixed = Isometry3::from_parts(
            Translation3::from(position),
            UnitQuaternion::from_euler_angles(
                p.roll_deg.to_radians(),
                p.pitch_deg.to_radians(),
                yaw,
            ),
        );
        let invalid = |key, message: &str| SetupError::Invalid {
            key,
            message: message.into(),
        };
        let detector = DifferenceDetector::new(cfg.dynamic_radius_m)
            .ok_or_else(|| invalid("dynamic_radius_m", "must be positive"))?;
        let [l, w, h] = cfg.vehicle_size_m;
        let (f, m) = (cfg.vehicle_size_min_fraction, cfg.vehicle_size_margin_m);
        let identifier = ProbeIdentifier {
            gate: cfg.identify_gate_m,
            // Seen face-on (only the rear or only a side), the body is a plane: its smaller
            // extent can be nil, but its larger is at least the narrowest face, the width
            // (less the margin the sparse sampling of edges loses). A passer-by is narrower.
            size: ExpectedSize {
                length: Span {
                    min: (l * f).max(w - m),
                    max: l + m,
                },
                width: Span {
                    min: 0.0,
                    max: w + m,
                },
                height: span(h, f, m),
            },
        };
        let g = &cfg.gicp;
        let gicp = Gicp {
            max_correspondence: g.max_correspondence_m,
            max_iterations: g.max_iterations,
            min_inlier_ratio: g.min_inlier_ratio,
            min_relative_eigenvalue: g.min_relative_eigenvalue,
            ..Gicp::default()
        };
        let time = TimeSettings {
            max_distance: cfg.time_max_distance_m,
            max_ratio: cfg.time_max_ratio,
            min_isotropy: cfg.time_min_isotropy,
            body_gate: cfg.time_body_gate_m,
            min_heading_normal: cfg.time_min_heading_normal,
            min_body_weight: cfg.time_min_body_weight,
            max_body_rmse: cfg.time_max_body_rmse_m,
            ..TimeSettings::default()
        };
        let map = MapConfig {
            voxel_m: cfg.voxel_m,
            dynamic_bin_ns: period_ns,
            dynamic_ttl_ns: (cfg.dynamic_ttl_s * 1e9) as i64,
        };
        map.validate().map_err(|e| SetupError::Invalid {
            key: "voxel_m",
            message: e.to_string(),
        })?;
        Ok(Self {
            site,
            map_t_fixed,
            vehicle_t_lidar,
            voxel_m: cfg.voxel_m as f32,
            base_map_min_fraction: cfg.base_map_min_fraction,
            detector,
            clustering: EuclideanClustering {
                tolerance: cfg.cluster_tolerance_m,
                min_size: cfg.cluster_min_points,
                max_size: usize::MAX,
            },
            identifier,
            body_centre: Vector3::from(cfg.body_centre_in_vehicle_m),
            vehicle_size_m: [f64::from(l), f64::from(w), f64::from(h)],
            max_range_m: cfg.max_range_m,
            ground_clearance_m: cfg.ground_clearance_m,
            body_across_sigma_m: cfg.body_across_sigma_m,
            max_shift_m: cfg.gicp.max_shift_m,
            weak_tilt_min_relative_eigenvalue: cfg.gicp.weak_tilt_min_relative_eigenvalue,
            min_source_points: cfg.gicp.min_source_points,
            max_position_sigma_m: cfg.gicp.max_position_sigma_m,
            position_sigma_floor_m: cfg.gicp.position_sigma_floor_m,
            rotation_sigma_floor_deg: cfg.gicp.rotation_sigma_floor_deg,
            body_top_sigma_m: cfg.body_top_sigma_m,
            vehicle_top_m: cfg.body_centre_in_vehicle_m[2] + f64::from(h) / 2.0,
            ground_contact_sigma_m: cfg.ground_contact_sigma_m,
            vehicle_bottom_m: cfg.body_centre_in_vehicle_m[2] - f64::from(h) / 2.0,
            coverage_m: cfg.gicp.coverage_m,
            // The initial alignment is off by up to a metre (the fixed scanner sees one side
            // of the vehicle), so "near a moving object" needs that much slack.
            clean_radius_m: cfg.identify_gate_m.min(1.0),
            dynamic_radius_m: cfg.dynamic_radius_m,
            gicp,
            source_prep: GicpPrep {
                voxel: g.voxel_m,
                k: g.k,
            },
            // The base map is voxelised already.
            target_prep: GicpPrep { voxel: 0.0, k: g.k },
            interpolate_target: g.interpolate_target,
            time,
            time_k: cfg.time_k_for(period_ns),
            time_sigma_floor_ns: cfg.time_sigma_floor_ms * 1e6,
            time_position_sigma_m: cfg.time_position_sigma_m,
            mobile_clock_sigma_ns: (cfg.mobile_clock_sigma_ms * 1e6) as i64,
            map,
            nav_max_age_ns: 500_000_000,
        })
    }
}
