//! The JPRCS projection against PROJ's answers for all 19 zones
//! (`$TWINFUSE_SHARED_DATA/geodesy/jprcs_reference.csv`), forward and inverse, and the
//! `twinfuse georef` command on the same points.

use std::io::Write;
use std::process::{Command, Stdio};

use twinfuse::geo::{Geodetic, GridPoint, JprcsZone};
use twinfuse_testdata::shared_data;

struct Reference {
    zone: u8,
    epsg: u32,
    geo: Geodetic,
    grid: GridPoint,
}

fn reference() -> Option<Vec<Reference>> {
    let path = shared_data("geodesy/jprcs_reference.csv")?;
    let text = std::fs::read_to_string(&path).unwrap();
    let rows: Vec<Reference> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("zone"))
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
            Reference {
                zone: f[0] as u8,
                epsg: f[1] as u32,
                geo: Geodetic::new(f[2], f[3], f[4]),
                grid: GridPoint {
                    north_m: f[5],
                    east_m: f[6],
                    h_m: f[4],
                },
            }
        })
        .collect();
    assert_eq!(rows.len(), 779, "{}", path.display());
    Some(rows)
}

#[test]
fn forward_matches_proj_within_a_tenth_of_a_millimetre_in_every_zone() {
    let Some(rows) = reference() else { return };
    let mut worst = 0.0f64;
    for r in &rows {
        let z = JprcsZone::new(r.zone).unwrap();
        assert_eq!(z.epsg(), r.epsg);
        let p = z.forward(r.geo).unwrap();
        let err = (p.north_m - r.grid.north_m).hypot(p.east_m - r.grid.east_m);
        worst = worst.max(err);
        // The reference is printed to 0.1 mm, so its own rounding is up to 0.07 mm.
        assert!(
            err <= 1e-4,
            "zone {} {:?}: {p:?} vs {:?}",
            r.zone,
            r.geo,
            r.grid
        );
        assert_eq!(p.h_m, r.geo.h_m);
    }
    eprintln!("worst forward difference from PROJ: {:.3} mm", worst * 1e3);
}

#[test]
fn inverse_returns_the_reference_geodetic_positions() {
    let Some(rows) = reference() else { return };
    for r in &rows {
        let z = JprcsZone::new(r.zone).unwrap();
        let g = z.inverse(r.grid).unwrap();
        // 1e-9 deg is 0.1 mm on the ground; the grid values are rounded to 0.1 mm.
        assert!(
            (g.lat_deg - r.geo.lat_deg).abs() < 2e-9 && (g.lon_deg - r.geo.lon_deg).abs() < 2e-9,
            "zone {}: {g:?} vs {:?}",
            r.zone,
            r.geo
        );
    }
}

fn georef(args: &[&str], stdin: &str) -> (bool, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_twinfuse"))
        .arg("georef")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A command that rejects its arguments exits without reading: a broken pipe is fine.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn georef_command_converts_stdin_both_ways() {
    let Some(rows) = reference() else { return };
    let zone9: Vec<&Reference> = rows.iter().filter(|r| r.zone == 9).collect();
    let input: String = zone9
        .iter()
        .map(|r| format!("{},{},{}\n", r.geo.lat_deg, r.geo.lon_deg, r.geo.h_m))
        .collect();
    let (ok, out, err) = georef(&["--zone", "9"], &input);
    assert!(ok, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), zone9.len());
    for (line, r) in lines.iter().zip(&zone9) {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        assert!((f[0] - r.grid.north_m).abs() <= 1e-4, "{line}");
        assert!((f[1] - r.grid.east_m).abs() <= 1e-4, "{line}");
        assert_eq!(f[2], r.geo.h_m);
    }
    let (ok, back, err) = georef(&["--zone", "9", "--inverse"], &out);
    assert!(ok, "{err}");
    for (line, r) in back.lines().zip(&zone9) {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        assert!((f[0] - r.geo.lat_deg).abs() < 2e-9, "{line}");
        assert!((f[1] - r.geo.lon_deg).abs() < 2e-9, "{line}");
    }
}

#[test]
fn georef_names_the_bad_line_and_keeps_the_good_ones() {
    let (ok, out, err) = georef(&["--zone", "9"], "36,139.8333333333,0\n36,oops,0\n");
    assert!(!ok);
    assert_eq!(out.lines().count(), 1, "the good line is still converted");
    assert!(err.contains("line 2"), "{err}");
    let (ok, _, err) = georef(&["--zone", "20"], "36,139,0\n");
    assert!(!ok);
    assert!(err.contains("zone 20"), "{err}");
}
