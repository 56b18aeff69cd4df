//! The host clock's discipline: what the kernel (adjtimex), chrony and linuxptp say,
//! turned into the host clock's source and one-sigma uncertainty ([`HostClock`]). The
//! parsers and [`HostClock::assess`] are pure; [`probe`] is the only part that does I/O.

mod chrony;
mod kernel;
mod linuxptp;
pub mod probe;

pub use chrony::{ChronyLeap, ChronyTracking};
pub use kernel::{KernelClock, KernelState};
pub use linuxptp::{PortState, PtpStatus};

/// What disciplines the host clock (and so every kernel receive time).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HostSync {
    /// Through linuxptp (ptp4l locked to a grandmaster) or a PHC reference in chrony.
    Ptp,
    /// A PPS / GNSS reference clock in chrony.
    Pps,
    /// NTP (chrony, or the kernel's own discipline state).
    Ntp,
    /// Nothing says it is synchronised.
    Unsynchronised,
    /// Not measured: replay of a capture, whose host is unknown; the configured sigma.
    Configured,
}

impl HostSync {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ptp => "ptp",
            Self::Pps => "pps",
            Self::Ntp => "ntp",
            Self::Unsynchronised => "unsynchronised",
            Self::Configured => "configured",
        }
    }
}

/// The host clock's state as the clock models use it.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct HostClock {
    pub sync: HostSync,
    /// One sigma of a host timestamp against true time, ns.
    pub sigma_ns: i64,
    /// The kernel's TAI - UTC (0 or absent when nobody set it).
    pub kernel_tai_offset_s: Option<i32>,
    /// Which sources answered, for logs and reports.
    pub basis: String,
}

/// A floor for a PTP-disciplined system clock: phc2sys keeps CLOCK_REALTIME within about a
/// microsecond of the PHC, and software receive stamps add a few more.
const PTP_HOST_FLOOR_NS: i64 = 10_000;
/// A floor for an NTP-disciplined host whose tools report less (LAN NTP is good to ~100 us).
const NTP_HOST_FLOOR_NS: i64 = 100_000;

impl HostClock {
    /// A host clock known only by configuration (replay).
    pub fn configured(sigma_ns: i64) -> Self {
        Self {
            sync: HostSync::Configured,
            sigma_ns,
            kernel_tai_offset_s: None,
            basis: "configured (host of the capture not measured)".into(),
        }
    }

    pub fn is_synchronised(&self) -> bool {
        !matches!(self.sync, HostSync::Unsynchronised)
    }

    /// Combines what answered; `unsync_sigma_ns` is the uncertainty claimed when nothing
    /// vouches for the clock (large: the configured NTP-level figure or more).
    pub fn assess(
        kernel: Option<&KernelClock>,
        chrony: Option<&ChronyTracking>,
        ptp: Option<&PtpStatus>,
        unsync_sigma_ns: i64,
    ) -> Self {
        let mut basis = Vec::new();
        if kernel.is_some() {
            basis.push("adjtimex");
        }
        if chrony.is_some() {
            basis.push("chronyc tracking");
        }
        if ptp.is_some() {
            basis.push("pmc");
        }
        let kernel_tai_offset_s = kernel.map(|k| k.tai_offset_s).filter(|&t| t != 0);
        let kernel_synced = kernel.is_some_and(KernelClock::is_synchronised);
        let ptp_locked = ptp.filter(|p| p.is_locked());
        let (sync, sigma_ns) = if let Some(c) = chrony.filter(|c| c.is_synchronised()) {
            let src = if c.is_phc() {
                HostSync::Ptp
            } else if c.is_pps() {
                HostSync::Pps
            } else {
                HostSync::Ntp
            };
            let floor = if src == HostSync::Ntp {
                NTP_HOST_FLOOR_NS
            } else {
                PTP_HOST_FLOOR_NS
            };
            (src, c.error_bound_ns().max(floor))
        } else if let (true, Some(p)) = (kernel_synced, ptp_locked) {
            // phc2sys marks the kernel synchronised; ptp4l says how close the PHC is.
            let off = p.master_offset_ns.map_or(0, i64::abs);
            (HostSync::Ptp, off.saturating_add(PTP_HOST_FLOOR_NS))
        } else if let (true, Some(k)) = (kernel_synced, kernel) {
            (HostSync::Ntp, k.sigma_ns().max(NTP_HOST_FLOOR_NS))
        } else {
            (HostSync::Unsynchronised, unsync_sigma_ns)
        };
        Self {
            sync,
            sigma_ns,
            kernel_tai_offset_s,
            basis: if basis.is_empty() {
                "no clock tools answered".into()
            } else {
                basis.join(" + ")
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_answers_means_unsynchronised_and_wide() {
        let h = HostClock::assess(None, None, None, 100_000_000);
        assert_eq!(h.sync, HostSync::Unsynchronised);
        assert_eq!(h.sigma_ns, 100_000_000);
        assert_eq!(h.basis, "no clock tools answered");
        assert!(!h.is_synchronised());
    }

    #[test]
    fn kernel_alone() {
        let synced = KernelClock::from_timex(0, 0x2001, 16_000, 45, 37);
        let h = HostClock::assess(Some(&synced), None, None, 100_000_000);
        assert_eq!(h.sync, HostSync::Ntp);
        assert_eq!(h.sigma_ns, 100_000);
        assert_eq!(h.kernel_tai_offset_s, Some(37));
        let unsync = KernelClock::from_timex(5, 0x0041, 16_000_000, 16_000_000, 0);
        let h = HostClock::assess(Some(&unsync), None, None, 100_000_000);
        assert_eq!(h.sync, HostSync::Unsynchronised);
        assert_eq!(h.kernel_tai_offset_s, None);
    }

    #[test]
    fn chrony_wins_and_names_its_reference() {
        let k = KernelClock::from_timex(0, 0x2001, 1_000, 100, 37);
        let c = ChronyTracking::parse_csv(chrony::tests::NTP_CSV).unwrap();
        let h = HostClock::assess(Some(&k), Some(&c), None, 100_000_000);
        assert_eq!(h.sync, HostSync::Ntp);
        assert_eq!(h.basis, "adjtimex + chronyc tracking");
        // |system time| 10.1 us + root delay / 2 8.1 ms + root dispersion 1.2 ms.
        assert_eq!(h.sigma_ns, 9_371_230);
        let pps = ChronyTracking::parse_csv(chrony::tests::PPS_CSV).unwrap();
        let h = HostClock::assess(Some(&k), Some(&pps), None, 100_000_000);
        assert_eq!(h.sync, HostSync::Pps);
        assert_eq!(h.sigma_ns, PTP_HOST_FLOOR_NS);
    }

    #[test]
    fn linuxptp_with_phc2sys() {
        let k = KernelClock::from_timex(0, 0x2001, 0, 0, 37);
        let p = PtpStatus::parse(linuxptp::tests::LOCKED).unwrap();
        let h = HostClock::assess(Some(&k), None, Some(&p), 100_000_000);
        assert_eq!(h.sync, HostSync::Ptp);
        assert_eq!(h.sigma_ns, 310 + PTP_HOST_FLOOR_NS);
        let lost = PtpStatus::parse(linuxptp::tests::LISTENING).unwrap();
        let h = HostClock::assess(Some(&k), None, Some(&lost), 100_000_000);
        assert_eq!(h.sync, HostSync::Ntp);
    }
}
