//! Clock-fault flags carried on every [`super::Stamp`]: what went wrong with the clock
//! chain around the time the stamp was made, so no output time jumps silently.

bitflags::bitflags! {
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub struct ClockFlags: u8 {
        /// A clock step (sensor reboot or jump, PTP re-convergence, host NTP step) was
        /// confirmed just before this stamp; the model restarted.
        const STEP = 1;
        /// Delays left the envelope: a step is suspected but not yet confirmed; the stamp
        /// was mapped with the model from before.
        const SUSPECT = 1 << 1;
        /// The model (re)started recently and fits offset only: the uncertainty includes the
        /// sensor's worst-case rate error.
        const CONVERGING = 1 << 2;
        /// A PTP- or GNSS-mode sensor is not locked (lost master, counter since boot, or
        /// stamps drifting against a synchronised host); mapped through the host clock.
        const SYNC_LOST = 1 << 3;
        /// The host clock is not synchronised: the stamp is only as good as its free run.
        const HOST_UNSYNC = 1 << 4;
    }
}

impl ClockFlags {
    /// The set flags' names, as `inspect` reports them.
    pub fn names(self) -> Vec<&'static str> {
        self.iter_names()
            .map(|(name, _)| match name {
                "STEP" => "step",
                "SUSPECT" => "suspect",
                "CONVERGING" => "converging",
                "SYNC_LOST" => "sync_lost",
                _ => "host_unsync",
            })
            .collect()
    }
}

impl serde::Serialize for ClockFlags {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.names())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_in_bit_order() {
        let f = ClockFlags::STEP | ClockFlags::HOST_UNSYNC | ClockFlags::CONVERGING;
        assert_eq!(f.names(), ["step", "converging", "host_unsync"]);
        assert!(ClockFlags::empty().names().is_empty());
        assert_eq!(
            serde_json::to_string(&ClockFlags::SYNC_LOST)
                .ok()
                .as_deref(),
            Some("[\"sync_lost\"]")
        );
    }
}
