//! Recorded point packets for an emulated device to send at their capture times instead of
//! ray-casting its own: a scenario whose captures were written first, streamed live. The
//! captures' times are the packets' arrivals on the host (Unix UTC), so a live run made with
//! a start just ahead of the host clock sends each packet when the host clock reaches it.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use etherparse::{SlicedPacket, TransportSlice};
use pcap_file::pcap::PcapReader;

use crate::SimError;

/// UDP payloads with the host time (Unix UTC ns) they are due at, in capture order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Playback {
    packets: Vec<(i64, Vec<u8>)>,
}

impl Playback {
    /// Every UDP payload of an Ethernet pcap (the simulator's own captures). A record that is
    /// not Ethernet/IPv4/UDP is an error naming its place: these files are the project's own.
    pub fn from_pcap(path: &Path) -> Result<Self, SimError> {
        let err = |reason: String| SimError::Pcap {
            path: path.to_path_buf(),
            reason,
        };
        let file = File::open(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut reader = PcapReader::new(BufReader::new(file)).map_err(|e| err(e.to_string()))?;
        let mut packets = Vec::new();
        while let Some(rec) = reader.next_packet() {
            let rec = rec.map_err(|e| err(format!("record {}: {e}", packets.len())))?;
            let udp = match SlicedPacket::from_ethernet(&rec.data) {
                Ok(SlicedPacket {
                    transport: Some(TransportSlice::Udp(udp)),
                    ..
                }) => udp,
                _ => {
                    return Err(err(format!(
                        "record {} is not Ethernet/IP/UDP",
                        packets.len()
                    )));
                }
            };
            let due = i64::try_from(rec.timestamp.as_nanos())
                .map_err(|_| err(format!("record {}: time out of range", packets.len())))?;
            packets.push((due, udp.payload().to_vec()));
        }
        Ok(Self { packets })
    }

    pub fn len(&self) -> usize {
        self.packets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.packets.is_empty()
    }

    /// Index of the first packet due at or after `unix_ns`.
    pub fn first_due_from(&self, unix_ns: i64) -> usize {
        self.packets.partition_point(|p| p.0 < unix_ns)
    }

    /// The packet at `i`: (due Unix UTC ns, payload).
    pub fn get(&self, i: usize) -> Option<(i64, &[u8])> {
        self.packets.get(i).map(|(t, p)| (*t, p.as_slice()))
    }
}
