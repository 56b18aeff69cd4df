//! `roadside.toml`: the daemon configuration that replays a generated scenario, made from
//! its facts so device addresses, ports and mountings cannot disagree with the captures.

use nalgebra::Isometry3;

use super::facts::{LivoxFacts, ScenarioFacts};
use super::site::iso_of;

pub const CONFIG_FILE: &str = "roadside.toml";
pub const HOST_IP: &str = "192.168.1.50";

/// A value rounded to 1e-9 (nm, nano-degrees: far below any effect) so the file reads
/// `20.0`, not the `20.000000000000004` of a quaternion round trip.
fn num(v: f64) -> String {
    let r = (v * 1e9).round() / 1e9;
    format!("{:?}", if r == 0.0 { 0.0 } else { r })
}

/// `xyz` and `rpy_deg` of a pose, as the daemon's `extrinsic` takes them.
fn extrinsic(iso: &Isometry3<f64>) -> String {
    let t = iso.translation.vector;
    let (r, p, y) = iso.rotation.euler_angles();
    format!(
        "{{ xyz = [{}, {}, {}], rpy_deg = [{}, {}, {}] }}",
        num(t.x),
        num(t.y),
        num(t.z),
        num(r.to_degrees()),
        num(p.to_degrees()),
        num(y.to_degrees())
    )
}

fn livox_sensor(
    name: &str,
    l: &LivoxFacts,
    cmd_port: u16,
    mount: &Isometry3<f64>,
    period_ms: f64,
) -> String {
    format!(
        r#"[[sensor]]
name = "{name}"
kind = "livox"
ptp_timescale = "tai"
extrinsic = {extrinsic}
[sensor.livox]
model = "{model}"
broadcast_code = "{code}"
ip = "{ip}"
host_ip = "{HOST_IP}"
data_port = {port}
cmd_port = {cmd_port}
frame_period_ms = {period_ms:?}

"#,
        extrinsic = extrinsic(mount),
        model = l.model,
        code = l.broadcast_code,
        ip = l.device_ip,
        port = l.host_data_port,
    )
}

pub fn config_text(f: &ScenarioFacts) -> String {
    let period_ms = f.frame_period_ns as f64 * 1e-6;
    let p = &f.probe;
    let [ax, ay, az] = p.antenna_in_vehicle_m.map(num);
    let mut s = format!(
        "# Replay of the simulated roadside scenario \"{}\" (seed {}):\n\
         #   twinfuse replay --config roadside.toml {} {} \\\n\
         #       --serial gnss={} --serial ahrs={}\n\
         # The fixed AVIA's extrinsic is its pose in the world frame (local ENU at\n\
         # {:.6} N {:.6} E); the probe's are its mountings on the vehicle.\n\n\
         [daemon]\nrate_hz = 100.0\n\n",
        f.name,
        f.seed,
        f.fixed.lidar.capture,
        p.lidar.capture,
        p.gnss_log,
        p.ahrs_log,
        f.world_origin.lat_deg,
        f.world_origin.lon_deg,
    );
    // The fixed scanner's points stay in its own frame: `[roadside].fixed_pose` (its survey)
    // puts them into the map, as a real site is set up.
    s += &livox_sensor(
        "fixed",
        &f.fixed.lidar,
        55501,
        &Isometry3::identity(),
        period_ms,
    );
    s += &livox_sensor(
        "probe",
        &p.lidar,
        55502,
        &iso_of(&p.lidar_to_vehicle),
        period_ms,
    );
    s += &format!(
        r#"[[serial]]
name = "gnss"
kind = "ublox"
path = "/dev/ttyGNSS"
baud = 460800
lever_arm = [{ax}, {ay}, {az}]

[[serial]]
name = "ahrs"
kind = "xsens"
path = "/dev/ttyAHRS"
baud = 921600
extrinsic = {ahrs}

[roadside]
fixed = "fixed"
probe = "probe"
gnss = "gnss"
ahrs = "ahrs"
fixed_pose = {{ lat_deg = {lat:?}, lon_deg = {lon:?}, h_m = {h}, heading_deg = {heading}, pitch_deg = {pitch}, roll_deg = {roll} }}
map_frame = {{ jprcs_zone = {zone} }}
# The probe's body covers any voxel for 1.3 s (2 m at 1.5 m/s): over three seconds it
# stays below the base map's share of frames and is not taken for scenery.
base_map = {{ seconds = 3.0 }}
vehicle_size_m = [{vl}, {vw}, {vh}]
body_centre_in_vehicle_m = [0.0, 0.0, {bz}]
output = "out/roadside"

[[sink]]
path = "out/points"
input = "points"
formats = ["pcd"]

[[sink]]
path = "out/nav"
input = "nav"
formats = ["jsonl"]
queue = 4096
"#,
        ahrs = extrinsic(&iso_of(&p.ahrs_to_vehicle)),
        lat = f.fixed.position.lat_deg,
        lon = f.fixed.position.lon_deg,
        h = num(f.fixed.position.h_m),
        heading = num(f.fixed.heading_deg),
        pitch = num(f.fixed.pitch_deg),
        roll = num(f.fixed.roll_deg),
        zone = f.jprcs_zone,
        vl = num(p.vehicle_size_m[0]),
        vw = num(p.vehicle_size_m[1]),
        vh = num(p.vehicle_size_m[2]),
        bz = num(p.vehicle_size_m[2] / 2.0),
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_as_written() {
        assert_eq!(num(20.000000000000004), "20.0");
        assert_eq!(num(-0.0), "0.0");
        assert_eq!(num(1.6923377980788397e-15), "0.0");
        assert_eq!(num(-13.5), "-13.5");
        assert_eq!(num(0.61), "0.61");
    }
}
