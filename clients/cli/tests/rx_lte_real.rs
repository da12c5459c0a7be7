//! `cellnav rx lte --json` on real rtl-sdr captures (`/work/shared/data/lte/rtlsdr`, known
//! answers in its `known-cells.csv`; skipped with a message when absent).
//!
//! What is asserted is what the receiver achieves on these captures today: a floor for
//! regressions, not the whole of the known answers (the other captures and cells are listed in
//! the closing notes of issue 16 with their figures).
//!
//! The 0.8 s captures disagree with `known-cells.csv`, which gives every file of a band the
//! offsets of one scanner run: in `f2645_s1.92_g0_0.8s` both cells decode their MIB (CRC good)
//! and their CRS at -95.6 kHz, 6.3 kHz from the -89.3 kHz listed; a 6 kHz error would leave
//! the four PBCH symbols 2.7 rad apart and no CRC would check. In `f2585_s1.92_g0_0.8s` all
//! three cells decode at -94.25 kHz, where the list has PCI 67 (-94.27 kHz) but 66 and 68 at
//! the other captures' -88 kHz. The sampling offsets agree (36.15 ppm against 33.85 ppm in the
//! 1 s capture of the same band): the dongle was 6 kHz lower when these were made.

mod common;

use common::{cellnav, stderr, stdout};
use std::path::PathBuf;

fn capture(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/lte/rtlsdr")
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
    let p = capture(name)?;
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
    assert!(c["pseudoranges"].as_u64().is_some_and(|n| n >= 2), "{c:#}");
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
}

#[test]
fn the_three_tdd_cells_of_the_2585_mhz_short_capture() {
    let Some(cells) = cells("f2585_s1.92_g0_0.8s") else {
        return;
    };
    let c67 = cell(&cells, 67);
    assert!((offset(c67) - -94267.5).abs() < 300.0, "{c67:#}");
    for pci in [66, 67, 68] {
        let c = cell(&cells, pci);
        check(c, "TDD");
        assert!((offset(c) - offset(c67)).abs() < 300.0, "{c:#}");
    }
    assert_eq!(cells.len(), 3, "{cells:#?}");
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
