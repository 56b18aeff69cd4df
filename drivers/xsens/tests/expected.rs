//! Every capture against the reference decoder's `expected/` outputs: one CSV row per
//! MTData2 message with the frame's stream offset and every field exactly (reals compared
//! as f64, so Float32, Fp12.20, Fp16.32 and Float64 all match bit for bit), and the counts
//! per MID and per XDI of `summary.json`, including the bytes skipped before the first sync.

mod common;

use common::{Cell, columns, parse_cell, read, read_csv, run};
use serde_json::Value;
use twinfuse_xsens::{FramingError, MessageId, xdi::DataId};

#[test]
fn every_message_equals_the_expected_csv() {
    for capture in common::CAPTURES {
        let Some(bytes) = read(capture) else { return };
        let stem = capture.trim_end_matches(".bin");
        let (header, rows) = read_csv(&format!("expected/{stem}.wide.csv")).unwrap();
        let (out, _) = run(&bytes, 4096);
        assert!(out.partial.is_empty(), "{capture}: {:?}", out.partial);
        assert_eq!(out.data.len(), rows.len(), "{capture}: message count");
        for (row, (offset, sample)) in rows.iter().zip(&out.data) {
            let ctx = format!("{capture} msg {}", row[1]);
            assert_eq!(row[0], capture);
            assert_eq!(row[2].parse::<u64>().unwrap(), *offset, "{ctx}: offset");
            let mine = columns(sample);
            let mut covered = 0;
            for (name, cell) in &mine {
                let col = header
                    .iter()
                    .position(|h| h == name)
                    .unwrap_or_else(|| panic!("{ctx}: no column {name}"));
                let text = row.get(col).map_or("", String::as_str);
                assert_eq!(&parse_cell(text, cell), cell, "{ctx}: {name} = {text}");
                covered += 1;
            }
            let filled = row.iter().skip(3).filter(|c| !c.is_empty()).count();
            assert_eq!(covered, filled, "{ctx}: fields decoded vs expected");
        }
    }
}

#[test]
fn counts_equal_the_summary() {
    let Some(path) = common::shared("expected/summary.json") else {
        return;
    };
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for entry in summary.as_array().unwrap() {
        let capture = entry["file"].as_str().unwrap();
        let bytes = read(capture).unwrap();
        assert_eq!(bytes.len() as u64, entry["bytes"].as_u64().unwrap());
        let (out, dec) = run(&bytes, 4096);
        let inv = dec.inventory();

        let mids: Vec<(u8, u64)> = inv.mids().map(|(m, c)| (m.raw(), c.count)).collect();
        let expected: Vec<(u8, u64)> = entry["frames_by_mid"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| {
                let hex = k
                    .split_whitespace()
                    .next()
                    .unwrap()
                    .trim_start_matches("0x");
                (u8::from_str_radix(hex, 16).unwrap(), v.as_u64().unwrap())
            })
            .collect();
        assert_eq!(mids, expected, "{capture}: frames by MID");
        assert_eq!(
            inv.mid(MessageId::MtData2).count,
            entry["mtdata2_messages"].as_u64().unwrap()
        );

        let ids = entry["data_ids"].as_object().unwrap();
        assert_eq!(inv.data_ids().len(), ids.len(), "{capture}: distinct XDIs");
        for (k, v) in ids {
            let hex = k
                .split_whitespace()
                .next()
                .unwrap()
                .trim_start_matches("0x");
            let id = DataId(u16::from_str_radix(hex, 16).unwrap());
            assert_eq!(inv.data_id_count(id), v.as_u64().unwrap(), "{capture}: {k}");
        }
        assert_eq!(inv.unknown_packets, 0);

        // Bytes before the first preamble are one skipped run at offset 0.
        let skipped = entry["framing"]["skipped_bytes"].as_u64().unwrap();
        let lead: u64 = out
            .framing
            .iter()
            .filter_map(|e| match *e {
                FramingError::Skipped { offset: 0, len } => Some(len),
                _ => None,
            })
            .sum();
        assert_eq!(lead, skipped, "{capture}: skipped before first sync");
        assert_eq!(dec.framing().checksum_errors, 0, "{capture}");
        println!("{capture}: framing {:?}", out.framing);
    }
}

#[test]
fn csv_cells_parse_like_the_decoder_writes_them() {
    // The CSV writes reals in Python repr; a Float32 value must survive the trip as f64.
    let v = f64::from(-7.255_745_f32);
    assert_eq!(
        parse_cell(&format!("{v:?}"), &Cell::Real(0.0)),
        Cell::Real(v)
    );
}
