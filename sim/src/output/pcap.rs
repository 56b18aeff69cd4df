//! Writes a simulation to a classic pcap (Ethernet, nanosecond timestamps = host arrival
//! time), plus each sensor's metadata JSON and the run's truth JSON beside it.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Duration;

use pcap_file::pcap::{PcapHeader, PcapPacket, PcapWriter};
use pcap_file::{DataLink, TsResolution};

use super::frames::{Endpoints, build_frames, mac_for};
use super::{sibling, write_file};
use crate::SimError;
use crate::config::SimConfig;
use crate::simulation::Simulation;
use crate::truth::Truth;

/// Capture options.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PcapOptions {
    /// Split datagrams into IPv4 fragments of at most this many IP bytes (e.g. 1500);
    /// `None` writes them whole, like a loopback capture.
    pub fragment_mtu: Option<usize>,
    /// UDP source port of sensor i is `source_port_base + i`.
    pub source_port_base: u16,
}

impl Default for PcapOptions {
    fn default() -> Self {
        Self {
            fragment_mtu: None,
            source_port_base: 50_000,
        }
    }
}

/// Simulates `duration_s` of `config` into `path`; returns the truth (also written).
pub fn write_pcap(config: SimConfig, duration_s: f64, path: &Path) -> Result<Truth, SimError> {
    let sim = Simulation::new(config, duration_s)?;
    write_pcap_with(&sim, path, &PcapOptions::default())
}

/// Writes `sim` to `path` with `options`; metadata goes to `<stem>.<sensor>.json`, truth
/// to `<stem>.truth.json`.
pub fn write_pcap_with(
    sim: &Simulation,
    path: &Path,
    options: &PcapOptions,
) -> Result<Truth, SimError> {
    let pcap_err = |e: pcap_file::PcapError| SimError::Pcap {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let file = File::create(path).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let header = PcapHeader {
        datalink: DataLink::ETHERNET,
        ts_resolution: TsResolution::NanoSecond,
        ..PcapHeader::default()
    };
    let mut writer = PcapWriter::with_header(BufWriter::new(file), header).map_err(pcap_err)?;
    let endpoints: Vec<Endpoints> = sim
        .sensors()
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let dst_ip = s.as_ouster().map_or([10, 5, 0, 1], |o| o.config().dest_ip);
            Endpoints {
                src_mac: mac_for(s.source_ip()),
                dst_mac: mac_for(dst_ip),
                src_ip: s.source_ip(),
                dst_ip,
                src_port: options.source_port_base.wrapping_add(i as u16),
                dst_port: 0,
            }
        })
        .collect();
    // IPv4 identification counts per source, as a sensor's stack would.
    let mut ip_ids = vec![0u16; endpoints.len()];
    let mut frames = Vec::new();
    for pkt in sim.packets() {
        let pkt = pkt?;
        let ep = Endpoints {
            dst_port: pkt.port,
            ..endpoints[pkt.sensor]
        };
        frames.clear();
        build_frames(
            &ep,
            ip_ids[pkt.sensor],
            &pkt.payload,
            options.fragment_mtu,
            &mut frames,
        )?;
        ip_ids[pkt.sensor] = ip_ids[pkt.sensor].wrapping_add(1);
        let ts = u64::try_from(pkt.host_time_ns).map_err(|_| SimError::Config {
            key: "start_tai_ns".into(),
            reason: format!("host time {} ns is before 1970", pkt.host_time_ns),
        })?;
        for f in &frames {
            let rec = PcapPacket::new(Duration::from_nanos(ts), f.len() as u32, f);
            writer.write_packet(&rec).map_err(pcap_err)?;
        }
    }
    writer
        .into_writer()
        .flush()
        .map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let mut truth = sim.truth();
    for (i, s) in sim.sensors().iter().enumerate() {
        if let Some(json) = s.metadata_json() {
            let meta_path = sibling(path, &format!("{}.json", s.name()));
            write_file(&meta_path, &json)?;
            truth.sensors[i].metadata_file = meta_path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned());
        }
    }
    let truth_path = sibling(path, "truth.json");
    let text = truth.to_json().map_err(|source| SimError::Json {
        path: truth_path.clone(),
        source,
    })?;
    write_file(&truth_path, &text)?;
    Ok(truth)
}
