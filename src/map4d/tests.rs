use super::*;

fn cfg() -> MapConfig {
    MapConfig {
        voxel_m: 0.1,
        dynamic_bin_ns: 100_000_000,
        dynamic_ttl_ns: 1_000_000_000,
    }
}

fn t(ms: i64) -> Timestamp {
    Timestamp::from_ns(ms * 1_000_000)
}

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

#[test]
fn static_voxels_keep_centroid_hits_and_first_last_seen() {
    let mut m = Map4d::new(cfg()).unwrap();
    m.integrate(
        Layer::Static,
        &[v(0.01, 0.02, 0.03), v(0.03, 0.04, 0.05)],
        t(500),
    );
    m.integrate(Layer::Static, &[v(0.05, 0.06, 0.07)], t(200));
    m.integrate(Layer::Static, &[v(-0.01, 0.0, 0.0)], t(300));
    assert_eq!(m.static_voxels(), 2, "x = -0.01 is in the voxel below zero");
    let all = m.query(&Region::everywhere(), t(0)..=t(1000));
    let p = all.iter().find(|p| p.voxel == VoxelKey([0, 0, 0])).unwrap();
    assert_eq!(p.hits, 3);
    assert!((p.position - v(0.03, 0.04, 0.05)).norm() < 1e-12);
    assert_eq!((p.first_seen, p.last_seen), (t(200), t(500)));
    // A time window before anything was seen finds nothing.
    assert!(m.query(&Region::everywhere(), t(0)..=t(100)).is_empty());
}

#[test]
fn dynamic_voxels_are_per_time_bin_and_expire() {
    let mut m = Map4d::new(cfg()).unwrap();
    m.integrate(Layer::Dynamic, &[v(1.0, 1.0, 0.0)], t(50));
    m.integrate(Layer::Dynamic, &[v(1.0, 1.0, 0.0)], t(150));
    m.integrate(Layer::Dynamic, &[v(2.0, 1.0, 0.0)], t(1250));
    assert_eq!(m.dynamic_voxels(), 3, "same voxel, two bins");
    let first_bin = m.query(&Region::everywhere(), t(0)..=t(99));
    assert_eq!(first_bin.len(), 1);
    assert_eq!(first_bin[0].layer, Layer::Dynamic);
    // At 1.15 s, bins ending before 0.15 s are gone: the first bin (0..0.1 s) only.
    m.expire(t(1150));
    assert_eq!(m.dynamic_voxels(), 2);
    assert_eq!(m.stats().expired_voxels, 1);
    assert!(m.query(&Region::everywhere(), t(0)..=t(99)).is_empty());
}

#[test]
fn region_query_and_rejected_points() {
    let mut m = Map4d::new(cfg()).unwrap();
    m.integrate(
        Layer::Static,
        &[v(0.0, 0.0, 0.0), v(5.0, 5.0, 0.0), v(f64::NAN, 0.0, 0.0)],
        t(10),
    );
    assert_eq!(m.stats().rejected_points, 1);
    let near = Region {
        min: v(-1.0, -1.0, -1.0),
        max: v(1.0, 1.0, 1.0),
    };
    let got = m.query(&near, t(0)..=t(20));
    assert_eq!(got.len(), 1);
    assert!(got[0].position.norm() < 1e-12);
}

#[test]
fn integration_is_deterministic() {
    let pts: Vec<Vector3<f64>> = (0..5000)
        .map(|i| {
            let f = f64::from(i);
            v((f * 0.37).sin() * 20.0, (f * 0.11).cos() * 20.0, f * 1e-3)
        })
        .collect();
    let build = || {
        let mut m = Map4d::new(cfg()).unwrap();
        for (k, chunk) in pts.chunks(700).enumerate() {
            let layer = if k % 2 == 0 {
                Layer::Static
            } else {
                Layer::Dynamic
            };
            m.integrate(layer, chunk, t(k as i64 * 40));
        }
        encode_pcd(&m.query(&Region::everywhere(), t(0)..=t(10_000)))
    };
    assert_eq!(build(), build());
}

#[test]
fn bad_config_names_the_key() {
    let mut c = cfg();
    c.voxel_m = 0.0;
    let e = Map4d::new(c).unwrap_err();
    assert!(e.to_string().contains("map.voxel_m"), "{e}");
}
