//! `cellnav rx lte` end to end on the srsRAN recordings (`/work/shared/data/lte/srsran`,
//! skipped with a message when absent) and on malformed inputs.

mod common;

use common::{cellnav, stderr, stdout};

use std::path::PathBuf;

fn data(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/lte/srsran")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: {} not found", p.display());
        None
    }
}

/// The table row of `pci` as (header -> cell) pairs.
fn row(table: &str, pci: &str) -> Vec<(String, String)> {
    let mut lines = table.lines().skip_while(|l| !l.starts_with("PCI"));
    let header: Vec<String> = lines
        .next()
        .expect("table header")
        .split_whitespace()
        .map(str::to_owned)
        .collect();
    let cells: Vec<String> = lines
        .find(|l| l.split_whitespace().next() == Some(pci))
        .unwrap_or_else(|| panic!("no row for PCI {pci} in\n{table}"))
        .split_whitespace()
        .map(str::to_owned)
        .collect();
    assert_eq!(header.len(), cells.len(), "{table}");
    header.into_iter().zip(cells).collect()
}

fn field<'a>(r: &'a [(String, String)], name: &str) -> &'a str {
    &r.iter().find(|(h, _)| h == name).expect(name).1
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cellnav-rx-lte-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn signal_1_92m_table_and_pseudorange_csv() {
    let Some(input) = data("signal.1.92M.dat") else {
        return;
    };
    let dir = temp_dir("csv");
    let out = dir.join("pr.csv");
    let o = cellnav(&[
        "rx",
        "lte",
        input.to_str().unwrap(),
        "--format",
        "cf32",
        "--sample-rate",
        "1.92e6",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    eprintln!("{text}");
    let r = row(&text, "150");
    // SOURCE.md: PCI 150, 2 ports, n50, PHICH normal, Ng = 1, SFN 28; FDD, normal CP.
    assert_eq!(
        (field(&r, "ports"), field(&r, "PRB"), field(&r, "SFN")),
        ("2", "50", "28")
    );
    assert_eq!((field(&r, "duplex"), field(&r, "CP")), ("FDD", "normal"));
    assert_eq!((field(&r, "PHICH"), field(&r, "Ng")), ("normal", "1"));
    assert_eq!(field(&r, "state"), "tracking");
    assert!(field(&r, "CRS-rejected").parse::<usize>().is_ok());
    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("pci,code_start_s,pseudorange_m,sigma_m")
    );
    let first: Vec<&str> = lines.next().expect("one pseudorange").split(',').collect();
    assert_eq!(first[0], "150");
    // SOURCE.md: subframe 0 starts at sample 0, so the frame start is 0 (to a sample, 156 m).
    let pr: f64 = first[2].parse().unwrap();
    assert!(pr.abs() < 156.2, "{pr}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn signal_10m_at_15_36_msps_gives_pci_150_as_jsonl() {
    let Some(input) = data("signal.10M.dat") else {
        return;
    };
    let dir = temp_dir("jsonl");
    let out = dir.join("pr.jsonl");
    let o = cellnav(&[
        "rx",
        "lte",
        input.to_str().unwrap(),
        "--format",
        "cf32",
        "--sample-rate",
        "15.36e6",
        "--out",
        out.to_str().unwrap(),
        "--output-format",
        "jsonl",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    eprintln!("{text}");
    let r = row(&text, "150");
    // Slot 0 only: no PBCH, so no MIB fields; ports and bandwidth from the CRS (SOURCE.md:
    // 2 ports, 50 PRB).
    assert_eq!(field(&r, "SFN"), "-");
    assert_eq!((field(&r, "ports"), field(&r, "PRB")), ("2*", "50*"));
    let line = std::fs::read_to_string(&out).unwrap();
    let v: serde_json::Value = serde_json::from_str(line.lines().next().unwrap()).unwrap();
    assert_eq!(v["pci"], 150);
    assert!(v["sigma_m"].as_f64().unwrap() > 0.0);
    std::fs::remove_dir_all(dir).ok();
}

/// signal.1.92M.dat as ci16_le (scaled to use the range), for SigMF recordings.
fn as_ci16(input: &PathBuf) -> Vec<u8> {
    let b = std::fs::read(input).unwrap();
    let f: Vec<f32> = b
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let peak = f.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    f.iter()
        .flat_map(|v| ((v / peak * 30_000.0).round() as i16).to_le_bytes())
        .collect()
}

fn meta(datatype: &str) -> String {
    format!(
        r#"{{"global": {{"core:datatype": "{datatype}", "core:sample_rate": 1920000,
             "core:version": "1.0.0"}},
            "captures": [{{"core:sample_start": 0, "core:frequency": 2.68e9}}],
            "annotations": []}}"#
    )
}

#[test]
fn sigmf_ci16_recording_and_a_mislabelled_one() {
    let Some(input) = data("signal.1.92M.dat") else {
        return;
    };
    let dir = temp_dir("sigmf");
    let base = dir.join("rec");
    std::fs::write(dir.join("rec.sigmf-data"), as_ci16(&input)).unwrap();
    std::fs::write(dir.join("rec.sigmf-meta"), meta("ci16_le")).unwrap();
    let o = cellnav(&["rx", "lte", base.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = row(&stdout(&o), "150");
    assert_eq!((field(&r, "ports"), field(&r, "SFN")), ("2", "28"));
    // The same data labelled cf32_le: 9601 * 4 bytes is not a whole number of 8-byte samples.
    std::fs::write(dir.join("rec.sigmf-meta"), meta("cf32_le")).unwrap();
    let o = cellnav(&["rx", "lte", base.to_str().unwrap(), "-q"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("rec.sigmf-data") && e.contains("38404 bytes") && e.contains("cf32_le"),
        "{e}"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn truncated_raw_file_and_bad_flags_are_named() {
    let dir = temp_dir("bad");
    let p = dir.join("cut.dat");
    std::fs::write(&p, vec![0u8; 8 * 1000 + 3]).unwrap();
    let path = p.to_str().unwrap();
    let o = cellnav(&[
        "rx",
        "lte",
        path,
        "--format",
        "cf32",
        "--sample-rate",
        "1.92e6",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("8003 bytes") && e.contains("not a whole number"),
        "{e}"
    );
    // No format for a raw file.
    let o = cellnav(&["rx", "lte", path, "--sample-rate", "1.92e6"]);
    assert!(
        !o.status.success() && stderr(&o).contains("--format"),
        "{}",
        stderr(&o)
    );
    // Below 1.92 Msps (8000 bytes of ci16: a whole number of samples).
    std::fs::write(&p, vec![0u8; 8000]).unwrap();
    let o = cellnav(&[
        "rx",
        "lte",
        path,
        "--format",
        "ci16",
        "--sample-rate",
        "1e6",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("1.92 Msps"),
        "{}",
        stderr(&o)
    );
    // Silence: no cell, and the reason.
    let o = cellnav(&[
        "rx",
        "lte",
        path,
        "--format",
        "ci16",
        "--sample-rate",
        "1.92e6",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("no LTE cell found"), "{}", stdout(&o));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn amarisoft_capture_prints_the_sib1_plmn_tac_and_cell_identity() {
    let Some(input) = data("signal.1.92M.amar.dat") else {
        return;
    };
    let o = cellnav(&[
        "rx",
        "lte",
        input.to_str().unwrap(),
        "--format",
        "cf32",
        "--sample-rate",
        "1.92e6",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    eprintln!("{text}");
    // SOURCE.md: PCI 1; its SIB1 (subframe 5, decoded by tests/control_real.rs of
    // cellnav-lte) carries PLMN 001-01 and TAC 1.
    let line = text
        .lines()
        .find(|l| l.starts_with("PCI 1:"))
        .unwrap_or_else(|| panic!("no system information line in\n{text}"));
    assert!(line.contains("PLMN 001-01,"), "{line}");
    assert!(line.contains("TAC 1,"), "{line}");
    assert!(line.contains("cell identity "), "{line}");
}
