//! `chronyc -c tracking`: the CSV form of chrony's tracking report. Fields, in order, as
//! chronyc's `process_cmd_tracking` prints them (chrony client.c; the chronyc(1) manual
//! documents each): reference ID (hex), reference name, stratum, ref time (s since 1970),
//! system time offset (s; positive = system clock slow), last offset, RMS offset,
//! frequency (ppm; positive = slow), residual frequency, skew, root delay, root dispersion,
//! update interval (s), leap status.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChronyLeap {
    Normal,
    InsertSecond,
    DeleteSecond,
    NotSynchronised,
    Unknown,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ChronyTracking {
    pub ref_id: u32,
    pub ref_name: String,
    pub stratum: u32,
    pub system_time_s: f64,
    pub rms_offset_s: f64,
    pub freq_ppm: f64,
    pub skew_ppm: f64,
    pub root_delay_s: f64,
    pub root_dispersion_s: f64,
    pub leap: ChronyLeap,
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ChronyParseError {
    #[error("chronyc tracking CSV: {found} fields, expected 14")]
    FieldCount { found: usize },
    #[error("chronyc tracking CSV field {index} ({name}): not a number: {text:?}")]
    Number {
        index: usize,
        name: &'static str,
        text: String,
    },
}

const NAMES: [&str; 14] = [
    "reference ID",
    "reference name",
    "stratum",
    "ref time",
    "system time",
    "last offset",
    "RMS offset",
    "frequency",
    "residual frequency",
    "skew",
    "root delay",
    "root dispersion",
    "update interval",
    "leap status",
];

impl ChronyTracking {
    /// The first line of `chronyc -c tracking` output.
    pub fn parse_csv(text: &str) -> Result<Self, ChronyParseError> {
        let line = text.lines().next().unwrap_or("");
        let f: Vec<&str> = line.trim().split(',').collect();
        if f.len() != NAMES.len() {
            return Err(ChronyParseError::FieldCount { found: f.len() });
        }
        let bad = |index: usize| ChronyParseError::Number {
            index,
            name: NAMES[index],
            text: f[index].to_owned(),
        };
        let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad(i));
        Ok(Self {
            ref_id: u32::from_str_radix(f[0], 16).map_err(|_| bad(0))?,
            ref_name: f[1].to_owned(),
            stratum: f[2].parse().map_err(|_| bad(2))?,
            system_time_s: num(4)?,
            rms_offset_s: num(6)?,
            freq_ppm: num(7)?,
            skew_ppm: num(9)?,
            root_delay_s: num(10)?,
            root_dispersion_s: num(11)?,
            leap: match f[13] {
                "Normal" => ChronyLeap::Normal,
                "Insert second" => ChronyLeap::InsertSecond,
                "Delete second" => ChronyLeap::DeleteSecond,
                "Not synchronised" => ChronyLeap::NotSynchronised,
                _ => ChronyLeap::Unknown,
            },
        })
    }

    pub fn is_synchronised(&self) -> bool {
        self.leap != ChronyLeap::NotSynchronised && self.ref_id != 0 && self.stratum < 16
    }

    fn ref_ascii(&self) -> [u8; 4] {
        self.ref_id.to_be_bytes()
    }

    /// A PHC refclock (phc2sys-less PTP: `refclock PHC /dev/ptp0`) names itself PHCn.
    pub fn is_phc(&self) -> bool {
        self.ref_ascii().starts_with(b"PHC") || self.ref_ascii().starts_with(b"PTP")
    }

    /// A PPS or GNSS refclock (`refclock PPS`, `SHM ... refid GPS`).
    pub fn is_pps(&self) -> bool {
        let r = self.ref_ascii();
        r.starts_with(b"PPS") || r.starts_with(b"GPS") || r.starts_with(b"GNS")
    }

    /// chrony's bound on the clock error: |system time offset| + root delay / 2 + root
    /// dispersion (the chronyc manual's "maximum error" of the tracking report).
    pub fn error_bound_ns(&self) -> i64 {
        let s = self.system_time_s.abs() + self.root_delay_s.abs() / 2.0 + self.root_dispersion_s;
        (s * 1e9).round() as i64
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// Recorded in the layout chronyc 4.x prints with `-c` (formats from client.c).
    pub const NTP_CSV: &str = "A29FC87B,ntp1.example.net,3,1711962000.123456789,0.000010132,-0.000012345,0.000023456,-12.345,-0.001,0.012,0.016222222,0.001249987,64.5,Normal\n";
    pub const PPS_CSV: &str = "50505300,PPS,1,1711962000.000000001,0.000000012,0.000000030,0.000000100,3.200,0.000,0.004,0.000000001,0.000002000,16.0,Normal\n";
    const UNSYNC_CSV: &str = "00000000,,0,0.000000000,0.000000000,0.000000000,0.000000000,0.000,0.000,0.000,1.000000000,1.000000000,0.0,Not synchronised\n";

    #[test]
    fn parses_the_three_kinds() {
        let n = ChronyTracking::parse_csv(NTP_CSV).unwrap();
        assert_eq!(n.ref_id, 0xA29F_C87B);
        assert_eq!(n.ref_name, "ntp1.example.net");
        assert_eq!(n.stratum, 3);
        assert_eq!(n.freq_ppm, -12.345);
        assert!(n.is_synchronised() && !n.is_phc() && !n.is_pps());
        let p = ChronyTracking::parse_csv(PPS_CSV).unwrap();
        assert!(p.is_pps() && p.is_synchronised());
        let u = ChronyTracking::parse_csv(UNSYNC_CSV).unwrap();
        assert_eq!(u.leap, ChronyLeap::NotSynchronised);
        assert!(!u.is_synchronised());
    }

    #[test]
    fn errors_name_the_field() {
        assert_eq!(
            ChronyTracking::parse_csv("506 Cannot talk to daemon"),
            Err(ChronyParseError::FieldCount { found: 1 })
        );
        let bad = NTP_CSV.replace("0.016222222", "n/a");
        assert_eq!(
            ChronyTracking::parse_csv(&bad),
            Err(ChronyParseError::Number {
                index: 10,
                name: "root delay",
                text: "n/a".into()
            })
        );
    }
}
