//! The projection against PROJ's answers for all 19 zones
//! (`$TWINFUSE_SHARED_DATA/geodesy/jprcs_reference.csv`): forward, batch and inverse, so
//! every speed change to the series is checked inside this crate.

use twinfuse_geo::{Geodetic, GridPoint, JprcsZone};
use twinfuse_testdata::shared_data;

fn reference() -> Option<Vec<(u8, Geodetic, GridPoint)>> {
    let path = shared_data("geodesy/jprcs_reference.csv")?;
    let text = std::fs::read_to_string(&path).unwrap();
    let rows: Vec<_> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("zone"))
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
            let grid = GridPoint {
                north_m: f[5],
                east_m: f[6],
                h_m: f[4],
            };
            (f[0] as u8, Geodetic::new(f[2], f[3], f[4]), grid)
        })
        .collect();
    assert_eq!(rows.len(), 779, "{}", path.display());
    Some(rows)
}

#[test]
fn forward_and_batch_match_proj_within_a_tenth_of_a_millimetre() {
    let Some(rows) = reference() else { return };
    let mut worst = 0.0f64;
    for zone in 1..=19 {
        let z = JprcsZone::new(zone).unwrap();
        let here: Vec<_> = rows.iter().filter(|r| r.0 == zone).collect();
        let pts: Vec<Geodetic> = here.iter().map(|r| r.1).collect();
        let mut batch = vec![here[0].2; pts.len()];
        z.forward_many(&pts, &mut batch).unwrap();
        for (r, b) in here.iter().zip(&batch) {
            let p = z.forward(r.1).unwrap();
            assert_eq!(&p, b, "batch and single point differ");
            let err = (p.north_m - r.2.north_m).hypot(p.east_m - r.2.east_m);
            worst = worst.max(err);
            assert!(err <= 1e-4, "zone {zone} {:?}: {p:?} vs {:?}", r.1, r.2);
        }
    }
    eprintln!("worst forward difference from PROJ: {:.4} mm", worst * 1e3);
}

#[test]
fn inverse_returns_the_reference_positions_within_2e_9_deg() {
    let Some(rows) = reference() else { return };
    let mut worst = 0.0f64;
    for (zone, geo, grid) in &rows {
        let g = JprcsZone::new(*zone).unwrap().inverse(*grid).unwrap();
        let err = (g.lat_deg - geo.lat_deg)
            .abs()
            .max((g.lon_deg - geo.lon_deg).abs());
        worst = worst.max(err);
        assert!(err < 2e-9, "zone {zone}: {g:?} vs {geo:?}");
    }
    eprintln!("worst inverse difference from PROJ: {worst:.2e} deg");
}
