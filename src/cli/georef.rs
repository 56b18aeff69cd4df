//! `twinfuse georef`: JGD2011 `lat,lon,h` lines to JPRCS `X_north,Y_east,h` (or back with
//! `--inverse`), stdin to stdout, because sites are set up from survey coordinates. A bad
//! line is reported with its number and skipped; the others are still converted.

use std::io::{BufRead, Write};

use anyhow::{Result, bail};
use twinfuse::geo::{Geodetic, GridPoint, JprcsZone};

pub fn cmd_georef(zone: u8, inverse: bool) -> Result<()> {
    let zone = JprcsZone::new(zone)?;
    let stdin = std::io::stdin().lock();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut bad = 0usize;
    for (i, line) in stdin.lines().enumerate() {
        let line = line?;
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        match convert(&zone, inverse, text) {
            Ok(s) => writeln!(out, "{s}")?,
            Err(e) => {
                bad += 1;
                eprintln!("stdin line {}: {e}: `{text}`", i + 1);
            }
        }
    }
    out.flush()?;
    if bad > 0 {
        bail!("{bad} line(s) could not be converted");
    }
    Ok(())
}

fn convert(zone: &JprcsZone, inverse: bool, text: &str) -> Result<String> {
    let fields: Vec<&str> = text
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|f| !f.is_empty())
        .collect();
    let [a, b, h] = fields[..] else {
        bail!("expected three numbers, found {}", fields.len());
    };
    let num = |s: &str, what: &str| -> Result<f64> {
        s.parse()
            .map_err(|_| anyhow::anyhow!("{what} `{s}` is not a number"))
    };
    let h = num(h, "height")?;
    Ok(if inverse {
        let g = zone.inverse(GridPoint {
            north_m: num(a, "X (northing)")?,
            east_m: num(b, "Y (easting)")?,
            h_m: h,
        })?;
        format!("{:.10},{:.10},{}", g.lat_deg, g.lon_deg, g.h_m)
    } else {
        let p = zone.forward(Geodetic::new(num(a, "latitude")?, num(b, "longitude")?, h))?;
        format!("{:.5},{:.5},{}", p.north_m, p.east_m, p.h_m)
    })
}
