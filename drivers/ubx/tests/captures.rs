//! Every capture of ../shared/data/gnss against the independent decoder's summary
//! (pyubx2 1.4.0): frames per UBX class/id, per NMEA sentence and per RTCM3 number, totals,
//! and no checksum or length error where it saw none.

mod common;

use common::{Rec, capture, run};
use serde_json::Value;
use twinfuse_ubx::FrameErrorKind;

fn summary() -> Option<Vec<Value>> {
    let path = twinfuse_testdata::shared_data("gnss/expected/summary.json")?;
    let text = std::fs::read_to_string(path).expect("summary.json");
    let v: Value = serde_json::from_str(&text).expect("summary.json parses");
    Some(v.as_array().expect("array").clone())
}

fn hex_byte(s: &str) -> u8 {
    u8::from_str_radix(s.trim_start_matches("0x"), 16).expect("hex byte")
}

#[test]
fn counts_per_message_type_equal_the_reference_decoder() {
    let Some(files) = summary() else { return };
    assert_eq!(files.len(), 12);
    for f in &files {
        let name = f["file"].as_str().expect("file");
        let bytes = capture(name).expect("capture listed in summary.json");
        let (recs, stats) = run(&bytes, 4096);

        let mut want_ubx = std::collections::BTreeMap::new();
        for (k, n) in f["ubx"].as_object().expect("ubx") {
            let mut parts = k.split(' ');
            let class = hex_byte(parts.next().expect("class"));
            let id = hex_byte(parts.next().expect("id"));
            want_ubx.insert((class, id), n.as_u64().expect("count"));
        }
        assert_eq!(stats.ubx, want_ubx, "{name}: UBX counts");

        let want_nmea: std::collections::BTreeMap<String, u64> = f["nmea"]
            .as_object()
            .expect("nmea")
            .iter()
            .map(|(k, n)| (k.clone(), n.as_u64().expect("count")))
            .collect();
        assert_eq!(stats.nmea, want_nmea, "{name}: NMEA counts");

        let want_rtcm: std::collections::BTreeMap<Option<u16>, u64> = f["rtcm3"]
            .as_object()
            .expect("rtcm3")
            .iter()
            .map(|(k, n)| (Some(k.parse().expect("number")), n.as_u64().expect("count")))
            .collect();
        assert_eq!(stats.rtcm3, want_rtcm, "{name}: RTCM3 counts");

        assert_eq!(
            stats.demux.ubx_frames,
            f["ubx_total"].as_u64().unwrap(),
            "{name}"
        );
        assert_eq!(
            stats.demux.nmea_sentences,
            f["nmea_total"].as_u64().unwrap(),
            "{name}"
        );
        assert_eq!(
            stats.demux.rtcm3_frames,
            f["rtcm3_total"].as_u64().unwrap(),
            "{name}"
        );

        // Checksum errors: the reference reports each as "... checksum ... invalid".
        let errors = f["errors"].as_object().expect("errors");
        let want_ck: u64 = errors
            .iter()
            .filter(|(k, _)| k.contains("checksum"))
            .map(|(_, n)| n.as_u64().unwrap())
            .sum();
        assert_eq!(
            stats.demux.checksum_errors(),
            want_ck,
            "{name}: checksum errors"
        );
        assert_eq!(stats.demux.length_errors(), 0, "{name}: length errors");
        assert_eq!(stats.decode_errors, 0, "{name}: typed decode errors");

        // A log the reference saw end mid-message ends in one truncation error here.
        let want_trunc = errors.keys().any(|k| k.contains("terminated"));
        let truncs = recs
            .iter()
            .filter(|r| matches!(r, Rec::FrameError(e) if e.kind == FrameErrorKind::Truncated))
            .count();
        assert!(truncs <= 1, "{name}");
        if want_trunc {
            assert_eq!(truncs, 1, "{name}: truncated tail");
        }

        // Every byte is in a frame, in garbage or in the truncated tail.
        let d = &stats.demux;
        assert_eq!(
            d.ubx_bytes + d.nmea_bytes + d.rtcm3_bytes + d.garbage_bytes + d.truncated_bytes,
            bytes.len() as u64,
            "{name}: byte accounting"
        );
        eprintln!(
            "{name}: {} UBX, {} NMEA, {} RTCM3, garbage {} runs / {} bytes, truncated {} bytes",
            d.ubx_frames,
            d.nmea_sentences,
            d.rtcm3_frames,
            d.garbage_runs,
            d.garbage_bytes,
            d.truncated_bytes
        );
    }
}
