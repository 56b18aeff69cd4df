//! One mobile frame through every step of the guarantee, in order: nav lookup, levelling,
//! identification and initial alignment, cleaning, G-ICP, time guarantee, integration. The
//! first step that fails gives the frame's reason and nothing after it runs.

use nalgebra::{Isometry3, Vector3};
use twinfuse_spatial::{IndexedCloud, Point, PositionVerdict, TimeVerdict};

use crate::batch::PointBatch;

use super::cpu::ThreadCpu;
use super::preprocess::{BaseMapState, level_mobile};
use super::record::{FramePoints, GeodeticOut, GuaranteeRecord};
use super::{RoadsideStage, buffers, identify, integrate, reasons, register, timeguard};

/// Speed and turn are taken over +-250 ms of the nav streams: over shorter spans RTK noise
/// is centimetres per second. A frame waits for nav this far past its stamp.
pub(crate) const MOTION_HALF_NS: i64 = 250_000_000;

impl RoadsideStage {
    /// One mobile frame through every step.
    pub(super) fn guarantee(&mut self, b: &PointBatch) -> GuaranteeRecord {
        let total = ThreadCpu::start();
        let mut rec = GuaranteeRecord {
            seq: b.seq,
            claimed_stamp_tai_ns: b.stamp.t.ns(),
            claimed_sigma_ns: self.s.mobile_clock_sigma_ns,
            points: FramePoints {
                input: b.len(),
                ..FramePoints::default()
            },
            ..GuaranteeRecord::default()
        };
        let reason = self.steps(b, &mut rec);
        rec.cpu.total_us = total.elapsed_ns() as f64 * 1e-3;
        if let Err(why) = reason {
            rec.reason = Some(why);
        }
        rec
    }

    fn steps(&mut self, b: &PointBatch, rec: &mut GuaranteeRecord) -> Result<(), String> {
        let stamp = b.stamp.t;
        let s = &self.s;
        let origin = s.site.origin;
        let full = |v: Vector3<f64>| -> [f64; 3] { (v + origin).into() };
        let ready = match &self.base {
            BaseMapState::Ready(r) => r,
            BaseMapState::Building { .. } => {
                self.stats.no_base_map += 1;
                return Err("base map: still being built from the first frames".into());
            }
            BaseMapState::Failed(e) => {
                self.stats.no_base_map += 1;
                return Err(format!("base map: {e}"));
            }
        };
        if b.period_ns != self.period_ns {
            self.stats.period_mismatch += 1;
            return Err(format!(
                "frame period {} ns differs from the fixed scanner's {} ns",
                b.period_ns, self.period_ns
            ));
        }
        let age = s.nav_max_age_ns;
        let (Some(att), Some(hint)) = (
            self.nav.attitude_at(stamp, age),
            self.nav.hint_at(stamp, age),
        ) else {
            self.stats.no_nav += 1;
            return Err(format!(
                "nav: no AHRS attitude and GNSS fix within {} ms of the stamp",
                age / 1_000_000
            ));
        };
        if let Ok(h) = s.site.local(hint.position) {
            rec.hint_position_m = Some(full(h));
        }
        let mut lap = ThreadCpu::start();
        // A probe without speed and turn is not deskewed, and its record says so.
        let motion = self.nav.motion_at(stamp, MOTION_HALF_NS, age);
        rec.deskew = motion.map(|m| [m.speed_mps, m.yaw_rate]);
        let lev = level_mobile(b, &att, motion.unwrap_or_default(), s);
        rec.points.far = lev.far;
        rec.points.levelled = lev.points.len();
        rec.cpu.preprocess_mobile_us = lap.lap_ns() as f64 * 1e-3;
        let Some(f0) = self.fixed.at(stamp) else {
            self.stats.no_fixed_frame += 1;
            return Err("no fixed frame stamped at the mobile stamp".into());
        };
        rec.cpu.preprocess_fixed_us = f0.preprocess_cpu_ns as f64 * 1e-3;
        let ground = ready.ground.as_ref().map(|g| (g, s.ground_clearance_m));
        let (dynamic0, newly_seen_ground) = f0.dynamic_objects(ground);
        rec.points.newly_seen_ground = newly_seen_ground;
        lap.lap_ns();
        let initial = identify::identify_and_align(&dynamic0, hint.position, lev.enu_yaw, s);
        rec.cpu.identify_us = lap.lap_ns() as f64 * 1e-3;
        let initial = initial.map_err(|e| {
            self.stats.not_identified += 1;
            format!("identify: {e}")
        })?;
        rec.identified_position_m = Some(full(initial.identified));
        let levelled_t_vehicle =
            Isometry3::from_parts(nalgebra::Translation3::identity(), lev.level);
        let lidar0 = initial.map_t_levelled * levelled_t_vehicle * s.vehicle_t_lidar;
        rec.initial_lidar_position_m = Some(full(lidar0.translation.vector));
        // Moving objects of the fixed frames within a frame of the stamp: the clock error
        // is up to about a frame, so any of them may be what the mobile scanner saw.
        let mut moving: Vec<Point> = Vec::new();
        for o in -1..=1i64 {
            if let Some(f) = self.fixed.at(stamp.saturating_add_ns(o * self.period_ns)) {
                moving.extend(f.dynamic_points());
            }
        }
        let moving = IndexedCloud::new(moving);
        let mut cleaned = Vec::new();
        let cs = identify::clean(
            &lev.points,
            &initial.map_t_levelled,
            &moving,
            &ready.map,
            s,
            &mut cleaned,
        );
        rec.points.on_moving_objects = cs.on_moving_objects;
        rec.points.outside_fixed_view = cs.outside_fixed_view;
        rec.cpu.align_clean_us = lap.lap_ns() as f64 * 1e-3;
        let registered = register::register(&cleaned, &lev.level, &initial, ready, s);
        rec.cpu.register_us = lap.lap_ns() as f64 * 1e-3;
        let registered = registered.map_err(|e| {
            self.stats.position_not_guaranteed += 1;
            format!("position: {e}")
        })?;
        let reg = &registered.reg;
        let pos = registered.map_t_lidar.translation.vector;
        rec.lidar_position_m = Some(full(pos));
        let q = registered.map_t_lidar.rotation;
        rec.lidar_rotation_wxyz = Some([q.w, q.i, q.j, q.k]);
        rec.lidar_geodetic = s.site.geodetic(&pos).ok().map(GeodeticOut::from);
        rec.position_sigma_m = registered.position_cov.map(|c| {
            [
                c[(0, 0)].max(0.0).sqrt(),
                c[(1, 1)].max(0.0).sqrt(),
                c[(2, 2)].max(0.0).sqrt(),
            ]
        });
        rec.rotation_sigma_deg = registered
            .rotation_sigma_rad
            .map(|r| r.map(f64::to_degrees));
        rec.inlier_ratio = Some(reg.inlier_ratio);
        rec.held_from_fixed_view = registered.held_from_fixed_view.clone();
        rec.height_from = registered.height_from.map(str::to_owned);
        rec.weak_tilt_accepted = registered.weak_tilt.map(|(d, _)| format!("{d:?}"));
        rec.min_relative_eigenvalue = Some(reg.degeneracy.relative_eigenvalues[0]);
        rec.weakest_direction = Some(format!("{:?}", reg.degeneracy.weakest));
        rec.gicp_iterations = Some(reg.iterations);
        rec.position_reason = reasons::position(&reg.verdict);
        rec.position_guaranteed = reg.verdict == PositionVerdict::Guaranteed;
        // The fixed scanner saw the body where the initial alignment put it; a registration
        // that moved it far from there found another minimum (a row of columns repeats
        // every few metres), however well conditioned that minimum is.
        let shift = (registered.map_t_levelled.translation.vector
            - initial.map_t_levelled.translation.vector)
            .xy()
            .norm();
        rec.registration_shift_m = Some(shift);
        if rec.position_guaranteed && shift > s.max_shift_m {
            rec.position_guaranteed = false;
            rec.position_reason = Some(format!(
                "the registration moved the body {shift:.2} m from where the fixed scanner saw \
                 it (> {} m)",
                s.max_shift_m
            ));
        }
        let sigma = rec
            .position_sigma_m
            .map_or(f64::INFINITY, |s| s.iter().copied().fold(0.0, f64::max));
        // NaN or no covariance: no stated sigma, no guarantee.
        let sigma_ok = sigma <= s.max_position_sigma_m;
        if rec.position_guaranteed && !sigma_ok {
            rec.position_guaranteed = false;
            rec.position_reason = Some(format!(
                "the stated position sigma {sigma:.3} m exceeds {} m",
                s.max_position_sigma_m
            ));
        }
        if !rec.position_guaranteed {
            self.stats.position_not_guaranteed += 1;
            return Err(format!(
                "position: {}",
                rec.position_reason.clone().unwrap_or_default()
            ));
        }
        let mut in_map = Vec::new();
        buffers::transform_into(&registered.map_t_levelled, &lev.points, &mut in_map);
        let mut mobile_ds = Vec::new();
        self.mobile_grid.downsample(&in_map, &mut mobile_ds);
        // The body where the registration puts it: map <- vehicle from map <- LiDAR.
        let map_t_vehicle = registered.map_t_lidar * s.vehicle_t_lidar.inverse();
        let body = timeguard::body_box(&map_t_vehicle, &s.body_centre, s.vehicle_size_m);
        let window =
            timeguard::TimeWindow::new(stamp, self.period_ns, s.time_k, &self.fixed, ground);
        let near = window.near_moving(&mobile_ds, s.time.max_distance, &body, s.time.body_gate);
        // The along-track position error is a time error of that over the speed; a probe
        // too slow to show the time gets an infinite sigma (the ratio test refuses it too).
        let speed = motion.map_or(0.0, |m| m.speed_mps.abs());
        let from_position_ns = if speed > 0.05 {
            s.time_position_sigma_m / speed * 1e9
        } else {
            f64::INFINITY
        };
        let floor = s.time_sigma_floor_ns.hypot(from_position_ns);
        let time = window.guarantee(&near, body, &s.time, floor);
        rec.cpu.time_us = lap.lap_ns() as f64 * 1e-3;
        let g = &time.guarantee;
        rec.time_offset_ns = Some(time.offset_ns);
        rec.time_sigma_ns = (time.sigma_ns < i64::MAX).then_some(time.sigma_ns);
        rec.points.time_points = g.overlap;
        rec.points.time_body_points = g.body_points;
        rec.time_ratio = Some(g.ratio);
        rec.time_isotropy = (g.overlap > 0).then_some(g.isotropy);
        rec.time_heading_normal = g.heading_normal;
        rec.time_body_rmse_m = g.body_rmse;
        rec.time_rmse_m = g.candidates.iter().map(|c| (c.offset, c.rmse)).collect();
        rec.time_reason = reasons::time(&g.verdict);
        rec.time_guaranteed = g.verdict == TimeVerdict::Guaranteed;
        // The fixed scanner's view of the body also checks the position: the body box at
        // the registered pose must hold the body points it saw (at the best offset).
        let misfit = match (g.body_rmse, g.body_points) {
            (_, 0) => Some("no body points near the registered body".to_owned()),
            (Some(r), _) if r > s.time.max_body_rmse => Some(format!(
                "the fixed scanner saw the body {r:.3} m RMS off the registered body \
                 (> {} m)",
                s.time.max_body_rmse
            )),
            _ => None,
        };
        if let Some(why) = misfit {
            rec.position_guaranteed = false;
            rec.time_guaranteed = false;
            rec.position_reason = Some(why.clone());
            self.stats.position_not_guaranteed += 1;
            return Err(format!("position: {why}"));
        }
        self.stats.position_guaranteed += 1;
        if rec.time_guaranteed && rec.time_sigma_ns.is_none() {
            // No speed to turn the position's error into time: a time without a sigma is
            // not a guarantee.
            rec.time_guaranteed = false;
            rec.time_reason = Some("no speed around the stamp to bound the time's error".into());
        }
        if !rec.time_guaranteed {
            self.stats.time_not_guaranteed += 1;
            return Err(format!(
                "time: {}",
                rec.time_reason.clone().unwrap_or_default()
            ));
        }
        self.stats.time_guaranteed += 1;
        let t = stamp.saturating_add_ns(time.offset_ns);
        rec.guaranteed_stamp_tai_ns = Some(t.ns());
        let done = integrate::integrate(
            &mut self.map,
            &ready.map,
            &mobile_ds,
            &origin,
            s.dynamic_radius_m,
            t,
        );
        rec.cpu.integrate_us = lap.lap_ns() as f64 * 1e-3;
        rec.points.integrated_static = done.static_points;
        rec.points.integrated_dynamic = done.dynamic_points;
        self.stats.integrated_static_points += done.static_points as u64;
        self.stats.integrated_dynamic_points += done.dynamic_points as u64;
        self.stats.guaranteed += 1;
        rec.guaranteed = true;
        self.track.push(pos + origin);
        Ok(())
    }
}
