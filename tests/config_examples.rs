//! Every example under `config/` is a valid configuration: the README points newcomers at
//! them, so a key renamed in the code must be renamed there too.

use std::path::Path;

use twinfuse::config::Config;

#[test]
fn every_example_config_parses() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            Config::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            seen += 1;
        }
    }
    assert!(seen >= 5, "only {seen} examples in {}", dir.display());
}

#[test]
fn the_roadside_example_sets_up_the_guarantee_stage() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/roadside_livox.toml");
    let cfg = Config::load(&path).unwrap();
    let r = cfg.roadside.as_ref().expect("a [roadside] section");
    assert_eq!(
        (r.fixed.as_str(), r.probe.as_str()),
        ("avia_fixed", "horizon_mobile")
    );
    let s = twinfuse::roadside::StageSettings::new(r, nalgebra::Isometry3::identity(), 100_000_000)
        .unwrap();
    // The site's origin is the AVIA's survey in zone IX (east, north, height): Tokyo
    // station lies about 6 km west and 35 km south of the zone's origin.
    let o = s.site.origin;
    assert!((-7_000.0..-5_000.0).contains(&o.x), "{o}");
    assert!((-36_000.0..-34_000.0).contains(&o.y), "{o}");
    assert!((o.z - 80.5).abs() < 1e-6, "{o}");
    // In the site-local frame the AVIA sits at the origin.
    assert!(s.map_t_fixed.translation.vector.norm() < 1e-6);
}
