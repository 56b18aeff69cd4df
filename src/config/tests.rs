use std::path::Path;

use super::*;

fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::parse(text, Path::new("test.toml"), Path::new("/cfg"))
}

const GOOD: &str = r#"
[daemon]
rate_hz = 50

[[sensor]]
name = "left"
kind = "ouster"
metadata = "left.json"
extrinsic = { xyz = [0.0, 0.3, 1.8], rpy_deg = [0.0, 0.0, 90.0] }

[[sensor]]
name = "right"
kind = "ouster"
host = "os-992101000280.local"
source = "10.5.0.2"

[fusion]
sensors = ["left", "right"]
fill = "paper"

[[sink]]
path = "out"
input = "fused"
formats = ["pcd", "png"]
"#;

#[test]
fn good_config_parses() {
    let c = parse(GOOD).unwrap();
    assert_eq!(c.sensors.len(), 2);
    assert_eq!(c.daemon.rate_hz, 50.0);
    assert_eq!(c.sensors[0].rcvbuf_bytes, 8 << 20);
    assert_eq!(c.fusion.as_ref().unwrap().fill, FillChoice::Paper);
    assert_eq!(
        c.resolve(Path::new("left.json")),
        Path::new("/cfg/left.json")
    );
    let t = c.sensors[0].extrinsic.vehicle_t_sensor();
    let p = t * nalgebra::Point3::new(1.0, 0.0, 0.0);
    assert!((p.x - 0.0).abs() < 1e-12 && (p.y - 1.3).abs() < 1e-12);
}

fn invalid_key(text: &str) -> String {
    match parse(text) {
        Err(ConfigError::Invalid { key, .. }) => key,
        other => panic!("expected an invalid-key error, got {other:?}"),
    }
}

#[test]
fn errors_name_the_key() {
    assert_eq!(
        invalid_key(&GOOD.replace("rate_hz = 50", "rate_hz = -1")),
        "daemon.rate_hz"
    );
    assert_eq!(
        invalid_key(&GOOD.replace("metadata = \"left.json\"", "")),
        "sensor[0].metadata"
    );
    assert_eq!(
        invalid_key(&GOOD.replace("[\"left\", \"right\"]", "[\"left\", \"rear\"]")),
        "fusion.sensors[1]"
    );
    assert_eq!(
        invalid_key(&GOOD.replace("name = \"right\"", "name = \"left\"")),
        "sensor[1].name"
    );
}

#[test]
fn unknown_keys_and_bad_types_name_the_key() {
    let e = parse(&GOOD.replace("rate_hz = 50", "rate_hz = 50\nspeed = 3"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("speed"), "{e}");
    let e = parse(&GOOD.replace("kind = \"ouster\"", "kind = \"velodyne\""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("velodyne") && e.contains("line"), "{e}");
}
