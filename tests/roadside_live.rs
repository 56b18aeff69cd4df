//! The roadside scenario live: `twinfuse demo --scenario roadside --live` generates it just
//! ahead of the host clock and plays it in real time over the devices' own transports (both
//! Livox devices emulated on loopback with discovery and handshake, the ZED-F9P's UBX and the
//! MTi's MT binary on pseudo-terminals) into the daemon's live path. Every device's data must
//! arrive and decode without an error, every probe frame must get a record, and the
//! guarantees given must hold against the truth, as they do in replay.

use std::process::Command;

fn line<'a>(out: &'a str, start: &str) -> &'a str {
    out.lines()
        .find(|l| l.trim_start().starts_with(start))
        .unwrap_or_else(|| panic!("no line starting {start:?} in:\n{out}"))
}

/// The number just before `word` in `text` ("24998 packets" -> 24998).
fn count_before(text: &str, word: &str) -> u64 {
    let at = text
        .find(word)
        .unwrap_or_else(|| panic!("{word:?} not in {text:?}"));
    text[..at]
        .split_whitespace()
        .last()
        .and_then(|n| n.trim_start_matches('(').parse().ok())
        .unwrap_or_else(|| panic!("no count before {word:?} in {text:?}"))
}

#[test]
fn the_roadside_scenario_runs_live_over_udp_and_ptys() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_twinfuse"))
        .args(["demo", "--scenario", "roadside", "--live", "--seconds", "6"])
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");

    // Every epoch and sample went out on its pty and was decoded from it without an error.
    let sent = line(&stdout, "devices sent:");
    let (epochs, samples) = (count_before(sent, "epochs"), count_before(sent, "samples"));
    assert_eq!((epochs, samples), (60, 600), "{sent}");
    let gnss = line(&stdout, "serial gnss (Ublox)");
    let ahrs = line(&stdout, "serial ahrs (Xsens)");
    for l in [gnss, ahrs] {
        assert!(l.contains("errors: framing 0, data 0, message 0"), "{l}");
    }
    assert_eq!(count_before(gnss, "fixes"), epochs, "{gnss}");
    assert_eq!(count_before(ahrs, "attitudes"), samples, "{ahrs}");

    // Both Livox devices were found by their broadcasts and streamed; loopback may drop
    // datagrams when the two cores are busy, so most (not all) must have arrived.
    let fixed = count_before(sent, "packets,");
    let probe = count_before(&sent[sent.find("HORIZON").unwrap_or(0)..], "packets;");
    let received: u64 = stdout
        .lines()
        .filter(|l| l.starts_with("socket "))
        .map(|l| count_before(l, "("))
        .sum();
    assert!(fixed > 10_000 && probe > 10_000, "{sent}");
    assert!(
        received * 10 >= (fixed + probe) * 9,
        "{received} of {fixed} + {probe}\n{stdout}"
    );

    // The stage ran on the live streams: a record per probe frame, guarantees given, and
    // none of them false.
    let json = dir.path().join("out/roadside/evaluation.json");
    let e: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert!(e["frames_in_truth"].as_u64().unwrap() >= 60, "{e}");
    assert_eq!(e["frames_evaluated"], e["frames_in_truth"], "{e}");
    assert_eq!(e["unmatched_records"], 0, "{e}");
    assert!(e["position_guaranteed"].as_u64().unwrap() >= 1, "{e}");
    // Live, nav lags the LiDARs by the receivers' latency: a frame handled before its nav
    // arrived would have no speed, and no time guarantee.
    assert!(e["time_guaranteed"].as_u64().unwrap() >= 1, "{e}");
    assert_eq!(e["false_guarantees"], 0, "{e}");
    for f in ["guarantee.jsonl", "map.pcd", "map.png"] {
        assert!(dir.path().join("out/roadside").join(f).is_file(), "{f}");
    }
}
