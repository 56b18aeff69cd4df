//! What a stream contained, for `twinfuse inspect` and the daemon's counters: frames per
//! message type (UBX class/id, NMEA address, RTCM3 number), errors, first/last epoch time.
//! The maps grow only when a new message type first appears, not per frame.

use std::collections::BTreeMap;

use crate::demux::DemuxStats;
use crate::time::GpsTime;

#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StreamStats {
    pub demux: DemuxStats,
    /// UBX frames per (class, id).
    pub ubx: BTreeMap<(u8, u8), u64>,
    /// NMEA sentences per address (e.g. `GNGGA`, `PUBX00`).
    pub nmea: BTreeMap<String, u64>,
    /// RTCM3 frames per message number (`None` for bodies too short to carry one).
    pub rtcm3: BTreeMap<Option<u16>, u64>,
    /// Valid UBX frames whose payload the typed decode rejected.
    pub decode_errors: u64,
    /// Code fields holding a value this crate does not know (decoded as `Unknown`).
    pub unknown_codes: u64,
    pub first_epoch: Option<GpsTime>,
    pub last_epoch: Option<GpsTime>,
}

impl StreamStats {
    pub(crate) fn count_ubx(&mut self, class: u8, id: u8) {
        *self.ubx.entry((class, id)).or_default() += 1;
    }

    pub(crate) fn count_nmea(&mut self, address: &[u8]) {
        // Lookup by &str first so a known sentence type allocates nothing.
        let name = String::from_utf8_lossy(address);
        if let Some(n) = self.nmea.get_mut(name.as_ref()) {
            *n += 1;
        } else {
            self.nmea.insert(name.into_owned(), 1);
        }
    }

    pub(crate) fn count_rtcm3(&mut self, number: Option<u16>) {
        *self.rtcm3.entry(number).or_default() += 1;
    }

    pub(crate) fn see_epoch(&mut self, t: GpsTime) {
        self.first_epoch.get_or_insert(t);
        self.last_epoch = Some(t);
    }

    pub fn ubx_count(&self, class: u8, id: u8) -> u64 {
        self.ubx.get(&(class, id)).copied().unwrap_or(0)
    }
}
