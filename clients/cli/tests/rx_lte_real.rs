//! `cellnav rx lte --json` on real rtl-sdr captures (`/work/shared/data/lte/rtlsdr`, known
//! answers in its `known-cells.csv`) and HackRF TDD captures (`../hackrf`, below); skipped with
//! a message when absent.
//!
//! What is asserted is what the receiver achieves on these captures today: a floor for
//! regressions, not the whole of the known answers (the other captures and cells are listed in
//! the closing notes of issue 16 with their figures).
//!
//! The 0.8 s captures disagree with `known-cells.csv`, which gives every file of a band the
//! offsets of one scanner run: in `f2645_s1.92_g0_0.8s` both cells decode their MIB (CRC good)
//! at -95.6 kHz, 6.3 kHz from the -89.3 kHz listed; a 6 kHz error would leave the four PBCH
//! symbols 2.7 rad apart and no CRC would check. In `f2585_s1.92_g0_0.8s` the cells decode at
//! -94.25 kHz, where the list has PCI 67 (-94.27 kHz) but 66 and 68 at the other captures'
//! -88 kHz.
//!
//! Both 0.8 s captures also lose samples: their PSS timing steps by +6 samples at 1.92 Msps
//! about every 80 ms (the receiver names each step, `the recording steps by ...`), on top of
//! the 26 ppm sampling-clock error that the PSS timing shows in every 2.6 GHz capture (their
//! carrier offsets alone would say 34-36 ppm). The receiver times its CRS across the steps;
//! its SSS and PSS combining and its tracking do not, and the weakest cell of
//! `f2585_s1.92_g0_0.8s`, PCI 67, is not found there (it was, by an earlier receiver whose
//! wrong 36 ppm drift happened to average the steps out; issue 16's notes carry the figures).

mod common;

use common::{cellnav, stderr, stdout};
use std::path::PathBuf;

fn capture(name: &str) -> Option<PathBuf> {
    capture_in("rtlsdr", name)
}

/// A capture of `../shared/data/lte/<folder>`.
fn capture_in(folder: &str, name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/lte")
        .join(folder)
        .join(format!("{name}.sigmf-meta"));
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: {} not found", p.display());
        None
    }
}

/// The cells of `rx lte --json` on `name`.
fn cells(name: &str) -> Option<Vec<serde_json::Value>> {
    cells_of(capture(name)?)
}

fn cells_of(p: PathBuf) -> Option<Vec<serde_json::Value>> {
    let out = cellnav(&["rx", "lte", p.to_str()?, "--json", "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("JSON");
    Some(doc["cells"].as_array().expect("cells").clone())
}

fn cell(cells: &[serde_json::Value], pci: u64) -> &serde_json::Value {
    cells
        .iter()
        .find(|c| c["pci"].as_u64() == Some(pci))
        .unwrap_or_else(|| panic!("PCI {pci} not found in {cells:#?}"))
}

/// Known cell facts every capture's cells share: 2 ports and 100 PRB from the MIB, confirmed
/// by it, with pseudoranges; duplex as listed.
fn check(c: &serde_json::Value, duplex: &str) {
    check_mib(c, duplex);
    assert!(c["pseudoranges"].as_u64().is_some_and(|n| n >= 2), "{c:#}");
}

/// Duplex as given, 2 ports and 100 PRB from a MIB whose CRC checked.
fn check_mib(c: &serde_json::Value, duplex: &str) {
    assert_eq!(c["duplex"], duplex, "{c:#}");
    assert_eq!(c["ports"], 2, "{c:#}");
    assert_eq!(c["n_rb"], 100, "{c:#}");
    assert_eq!(c["ports_from"], "MIB", "{c:#}");
    assert!(
        c["confirmed_by"]
            .as_str()
            .is_some_and(|s| s.contains("MIB")),
        "{c:#}"
    );
}

fn offset(c: &serde_json::Value) -> f64 {
    c["carrier_offset_hz"].as_f64().expect("offset")
}

#[test]
fn both_fdd_cells_of_the_1860_mhz_strong_capture() {
    let Some(cells) = cells("f1860_s1.92_g0_1s_strong") else {
        return;
    };
    for (pci, known) in [(142, -41800.6), (86, -41774.4)] {
        let c = cell(&cells, pci);
        check(c, "FDD");
        assert!((offset(c) - known).abs() < 300.0, "{c:#}");
    }
    // Phantoms: nothing else is reported.
    assert_eq!(cells.len(), 2, "{cells:#?}");
    // Tracked through the second: a pseudorange every 100 ms from the first.
    for c in &cells {
        assert!(c["pseudoranges"].as_u64().is_some_and(|n| n >= 9), "{c:#}");
        assert_eq!(c["state"], "tracking", "{c:#}");
    }
}

#[test]
fn both_tdd_cells_of_the_2645_mhz_capture_tracked_through_it() {
    let Some(cells) = cells("f2645_s1.92_g0_1s") else {
        return;
    };
    let c22 = cell(&cells, 22);
    check(c22, "TDD");
    let c21 = cell(&cells, 21);
    assert_eq!(c21["duplex"], "TDD", "{c21:#}");
    assert!(
        c21["confirmed_by"].as_str().is_some_and(|s| s != "none"),
        "{c21:#}"
    );
    // One site, one dongle: the offsets agree, and the listed one within 300 Hz.
    assert!((offset(c21) - offset(c22)).abs() < 300.0, "{cells:#?}");
    assert!((offset(c22) - -89323.3).abs() < 300.0, "{c22:#}");
    for c in [c21, c22] {
        assert!(c["pseudoranges"].as_u64().is_some_and(|n| n >= 9), "{c:#}");
        // The sampling-clock error from the PSS timing, not the carrier's 33.8 ppm.
        let ppm = c["sampling_offset_ppm"].as_f64().expect("ppm");
        assert!((ppm - 26.3).abs() < 1.0, "{c:#}");
    }
}

#[test]
fn the_tdd_cells_of_the_2585_mhz_short_capture_and_its_lost_samples() {
    let Some(p) = capture("f2585_s1.92_g0_0.8s") else {
        return;
    };
    let out = cellnav(&["rx", "lte", p.to_str().expect("utf-8"), "--json", "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("JSON");
    let cells = doc["cells"].as_array().expect("cells").clone();
    let c68 = cell(&cells, 68);
    assert!((offset(c68) - -94267.5).abs() < 300.0, "{c68:#}");
    for pci in [66, 68] {
        let c = cell(&cells, pci);
        check(c, "TDD");
        assert!((offset(c) - offset(c68)).abs() < 300.0, "{c:#}");
    }
    // PCI 67 is missed (see the module notes); nothing else is reported.
    assert_eq!(cells.len(), 2, "{cells:#?}");
    // The capture's steps of about +6 samples (3.1 us) are named.
    let err = stderr(&out);
    let steps = err.matches("the recording steps by +3.").count();
    assert!(steps >= 2, "{err}");
}

#[test]
fn both_tdd_cells_of_the_2645_mhz_short_capture() {
    let Some(cells) = cells("f2645_s1.92_g0_0.8s") else {
        return;
    };
    for pci in [21, 22] {
        check(cell(&cells, pci), "TDD");
    }
    // One network, one dongle: the two offsets agree (where the MIB decodes, not where the
    // list puts them: see the module notes).
    let (a, b) = (offset(cell(&cells, 21)), offset(cell(&cells, 22)));
    assert!((a - b).abs() < 300.0, "{a} vs {b}");
    assert_eq!(cells.len(), 2, "{cells:#?}");
}

/// PCI 354, which `known-cells.csv` does not list, in the three 1 s captures of 2585 MHz: its
/// MIB's CRC checks (with the 4-port mask, from frames combined over the 40 ms period) and its
/// SFN is PCI 68's, as the synchronised cells of one TDD network have: a cell, not a phantom.
#[test]
fn the_unlisted_pci_354_of_the_2585_mhz_captures_has_pci_68s_sfn() {
    for name in [
        "f2585_s1.92_g0_1s",
        "f2584.9_s1.92_g0_1s",
        "f2585.1_s1.92_g0_1s",
    ] {
        let Some(cells) = cells(name) else {
            return;
        };
        let (a, b) = (cell(&cells, 68), cell(&cells, 354));
        check(a, "TDD");
        assert_eq!(
            (b["duplex"].as_str(), b["ports"].as_u64()),
            (Some("TDD"), Some(4)),
            "{b:#}"
        );
        assert_eq!(b["ports_from"], "MIB", "{b:#}");
        assert_eq!(a["mib"]["sfn"], b["mib"]["sfn"], "{name}: {cells:#?}");
    }
}

// The real 20 MHz TDD HackRF captures
// (`/work/shared/data/lte/hackrf`, ci8 at 19.2 Msps, 80 ms; skipped with a message when
// absent). The captures come with no cell list; what is asserted is what the receiver
// decodes with good CRCs:
//
// - `_home`: PCI 144, MIB (2 ports, 100 PRB) and SIB1 with PLMN 460-00 and the `tdd-Config`
//   of the network's SIB1 the source gives (`f2585_sib1.per`: subframe assignment 2, special
//   subframes 7), though not its TAC and cell (4589 and 20712707 here, 4391 and 19031041
//   there: the source does not say which capture its message came from); PCI 397 with
//   its MIB from frames combined over the 40 ms period (no frame decodes alone).
// - `_should`: PCI 397, MIB combined over frames (CRC good).

/// The cells of `rx lte --json` on a HackRF capture.
fn hackrf(name: &str) -> Option<Vec<serde_json::Value>> {
    cells_of(capture_in("hackrf", name)?)
}

/// A tracked TDD cell of a HackRF capture: [`check_mib`], and pseudoranges (the receiver's
/// 10 Hz output gives one in 80 ms).
fn check_hackrf(c: &serde_json::Value) {
    check_mib(c, "TDD");
    assert!(c["pseudoranges"].as_u64().is_some_and(|n| n >= 1), "{c:#}");
}

#[test]
fn home_capture_decodes_sib1_of_its_tdd_cell() {
    let Some(cells) = hackrf("f2585_s19.2_bw20_0.08s_hackrf_home") else {
        return;
    };
    let c = cell(&cells, 144);
    check_hackrf(c);
    assert_eq!(c["plmns"], serde_json::json!(["460-00"]), "{c:#}");
    assert_eq!(
        c["tdd_config"],
        serde_json::json!({"subframe_assignment": 2, "special_subframe_patterns": 7}),
        "{c:#}"
    );
    check_hackrf(cell(&cells, 397));
}

#[test]
fn should_capture_decodes_the_mib_of_pci_397() {
    let Some(cells) = hackrf("f2585_s19.2_bw20_0.08s_hackrf_home_should") else {
        return;
    };
    check_hackrf(cell(&cells, 397));
}
