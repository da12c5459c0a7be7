//! `cellnav rx lte-report DIR`: the LTE receiver over every capture of a folder with a
//! `known-cells.csv` (columns `file,pci,duplex,ports,n_rb,carrier_offset_hz`, as in
//! `../shared/data/lte/rtlsdr/`), printed per capture and in total: the known cells found,
//! those missed, the confirmed cells the list does not have, each found cell's carrier-offset
//! error, its C/N0, and the sigma check of a static receiver (the spread of the difference of
//! two cells' pseudoranges about a straight line against the sigma the receiver reports for
//! it).

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use cellnav_lte::receiver::{CellStatus, LteReceiver, PseudorangeEpoch, ReceiverEvent};

use crate::cli::RxLteReportArgs;
use crate::output::{Align, Table, print_stdout};
use crate::recording::{InputFlags, Recording};
use crate::rx_lte::scanner_config;

/// One row of `known-cells.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownCell {
    /// Capture name (the SigMF base name).
    pub file: String,
    /// Physical cell identity.
    pub pci: u16,
    /// "FDD" or "TDD".
    pub duplex: String,
    /// Antenna ports.
    pub ports: usize,
    /// Resource blocks.
    pub n_rb: usize,
    /// Carrier offset seen in the capture, Hz.
    pub carrier_offset_hz: f64,
}

/// Parses `known-cells.csv`; a bad line is an error naming it.
pub fn parse_known(text: &str, source: &Path) -> Result<Vec<KnownCell>> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        bail!("{}: empty", source.display());
    };
    let want = "file,pci,duplex,ports,n_rb,carrier_offset_hz";
    if header.trim() != want {
        bail!(
            "{}: header is '{}', expected '{want}'",
            source.display(),
            header.trim()
        );
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let at = || format!("{} line {}", source.display(), i + 1);
        if f.len() != 6 {
            bail!("{}: {} fields, expected 6", at(), f.len());
        }
        out.push(KnownCell {
            file: f[0].to_owned(),
            pci: f[1]
                .parse()
                .with_context(|| format!("{}: pci '{}'", at(), f[1]))?,
            duplex: f[2].to_owned(),
            ports: f[3]
                .parse()
                .with_context(|| format!("{}: ports '{}'", at(), f[3]))?,
            n_rb: f[4]
                .parse()
                .with_context(|| format!("{}: n_rb '{}'", at(), f[4]))?,
            carrier_offset_hz: f[5]
                .parse()
                .with_context(|| format!("{}: carrier_offset_hz '{}'", at(), f[5]))?,
        });
    }
    Ok(out)
}

/// The static-receiver check of one pair of cells: the difference of their pseudoranges at
/// common epochs, a straight line (the two cells' clock drift) removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSpread {
    /// Epochs paired.
    pub epochs: usize,
    /// Standard deviation of the residuals (n - 2 degrees of freedom), m.
    pub spread_m: f64,
    /// RMS over the epochs of `sqrt(sigma_a^2 + sigma_b^2)`, the receiver's sigma of the
    /// difference, m.
    pub reported_m: f64,
}

impl PairSpread {
    /// `spread / reported`: 1 when the reported sigma tells the truth.
    pub fn ratio(&self) -> f64 {
        self.spread_m / self.reported_m
    }
}

/// [`PairSpread`] of two cells' epochs `(time s, pseudorange m, sigma m)`, paired when their
/// times are within `tolerance_s`; `None` with fewer than 4 pairs.
pub fn pair_spread(
    a: &[(f64, f64, f64)],
    b: &[(f64, f64, f64)],
    tolerance_s: f64,
) -> Option<PairSpread> {
    let mut pairs: Vec<(f64, f64, f64)> = Vec::new();
    for &(ta, pa, sa) in a {
        let nearest = b
            .iter()
            .min_by(|x, y| (x.0 - ta).abs().total_cmp(&(y.0 - ta).abs()))?;
        if (nearest.0 - ta).abs() <= tolerance_s {
            pairs.push((ta, pa - nearest.1, sa * sa + nearest.2 * nearest.2));
        }
    }
    let n = pairs.len();
    if n < 4 {
        return None;
    }
    let nf = n as f64;
    let (mt, md) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / nf,
        pairs.iter().map(|p| p.1).sum::<f64>() / nf,
    );
    let stt: f64 = pairs.iter().map(|p| (p.0 - mt).powi(2)).sum();
    let std_: f64 = pairs.iter().map(|p| (p.0 - mt) * (p.1 - md)).sum();
    let slope = if stt > 0.0 { std_ / stt } else { 0.0 };
    let ss: f64 = pairs
        .iter()
        .map(|p| (p.1 - md - slope * (p.0 - mt)).powi(2))
        .sum();
    Some(PairSpread {
        epochs: n,
        spread_m: (ss / (nf - 2.0)).sqrt(),
        reported_m: (pairs.iter().map(|p| p.2).sum::<f64>() / nf).sqrt(),
    })
}

/// What one capture gave.
struct CaptureReport {
    name: String,
    known: Vec<KnownCell>,
    cells: Vec<CellStatus>,
    counts: BTreeMap<u16, usize>,
    /// Mean C/N0 over each cell's pseudoranges, dB-Hz.
    cn0: BTreeMap<u16, f64>,
    pairs: Vec<(u16, u16, PairSpread)>,
    seconds: f64,
}

impl CaptureReport {
    /// The known cells the receiver reported.
    fn found(&self) -> impl Iterator<Item = &KnownCell> {
        self.known
            .iter()
            .filter(|k| offset_error(self, k).is_some())
    }

    /// The known cells it did not.
    fn missed(&self) -> impl Iterator<Item = &KnownCell> {
        self.known
            .iter()
            .filter(|k| offset_error(self, k).is_none())
    }

    /// The cells it reported that the list lacks.
    fn unlisted(&self) -> impl Iterator<Item = &CellStatus> {
        self.cells
            .iter()
            .filter(|c| !self.known.iter().any(|k| k.pci == c.cell.cell_id))
    }
}

fn run_capture(
    dir: &Path,
    name: &str,
    known: Vec<KnownCell>,
    args: &RxLteReportArgs,
) -> Result<CaptureReport> {
    let input = dir.join(format!("{name}.sigmf-data"));
    let rec = Recording::open(&InputFlags {
        input: &input,
        format: None,
        sample_rate: None,
        center_frequency: None,
    })?;
    let d = rec.description;
    let cfg = scanner_config(d.sample_rate_hz, d.center_frequency_hz, &args.receiver, &[]);
    let mut rx = LteReceiver::new(cfg).context("receiver settings")?;
    let mut epochs: Vec<PseudorangeEpoch> = Vec::new();
    let mut keep = |events: Vec<ReceiverEvent>| {
        epochs.extend(events.into_iter().filter_map(|e| match e {
            ReceiverEvent::Pseudorange(p) => Some(p),
            _ => None,
        }))
    };
    rec.for_each_block(|samples, _| {
        keep(rx.push(samples).context("receiver")?);
        Ok(())
    })?;
    keep(rx.finish().context("receiver")?);
    let cells = rx.cells();
    let mut counts = BTreeMap::new();
    let mut by_cell: BTreeMap<u16, Vec<(f64, f64, f64)>> = BTreeMap::new();
    for p in &epochs {
        *counts.entry(p.cell_id).or_default() += 1;
        by_cell
            .entry(p.cell_id)
            .or_default()
            .push((p.code_start_s, p.pseudorange_m, p.sigma_m));
    }
    let mut cn0: BTreeMap<u16, f64> = BTreeMap::new();
    for p in &epochs {
        *cn0.entry(p.cell_id).or_default() += p.cn0_db_hz / counts[&p.cell_id] as f64;
    }
    let ids: Vec<u16> = by_cell.keys().copied().collect();
    let mut pairs = Vec::new();
    for (i, &a) in ids.iter().enumerate() {
        for &b in &ids[i + 1..] {
            // Frame starts of cells a few km apart are microseconds apart; 4 ms pairs the
            // epochs of one frame and no other.
            if let Some(s) = pair_spread(&by_cell[&a], &by_cell[&b], 4e-3) {
                pairs.push((a, b, s));
            }
        }
    }
    Ok(CaptureReport {
        name: name.to_owned(),
        known,
        cells,
        counts,
        cn0,
        pairs,
        seconds: rec.samples as f64 / d.sample_rate_hz,
    })
}

/// Runs the report.
pub fn run(args: &RxLteReportArgs) -> Result<()> {
    let csv_path: PathBuf = args.dir.join("known-cells.csv");
    let text = fs::read_to_string(&csv_path)
        .with_context(|| format!("cannot read {}", csv_path.display()))?;
    let known = parse_known(&text, &csv_path)?;
    let mut names: Vec<String> = Vec::new();
    for k in &known {
        if !names.contains(&k.file) {
            names.push(k.file.clone());
        }
    }
    let mut reports = Vec::new();
    for name in &names {
        let k: Vec<KnownCell> = known.iter().filter(|k| &k.file == name).cloned().collect();
        let started = std::time::Instant::now();
        let r = run_capture(&args.dir, name, k, args)?;
        if !args.quiet {
            eprintln!(
                "cellnav: {name}: {:.1} s of signal in {:.1} s",
                r.seconds,
                started.elapsed().as_secs_f64()
            );
        }
        reports.push(r);
    }
    if args.json {
        let doc: Vec<serde_json::Value> = reports.iter().map(capture_json).collect();
        return print_stdout(&format!(
            "{:#}\n",
            serde_json::json!({ "captures": doc, "totals": totals(&reports) })
        ));
    }
    print_stdout(&render(&reports))
}

/// The carrier offset measured: the carrier loop's, once it has tracked, else the search's.
fn offset_hz(c: &CellStatus) -> f64 {
    if c.lock_time_s > 0.0 {
        c.doppler_hz
    } else {
        c.cell.cfo_hz
    }
}

fn offset_error(r: &CaptureReport, k: &KnownCell) -> Option<f64> {
    r.cells
        .iter()
        .find(|c| c.cell.cell_id == k.pci)
        .map(|c| offset_hz(c) - k.carrier_offset_hz)
}

fn capture_json(r: &CaptureReport) -> serde_json::Value {
    let known_ids: Vec<u16> = r.known.iter().map(|k| k.pci).collect();
    serde_json::json!({
        "capture": r.name,
        "known": known_ids,
        "found": r.found().map(|k| k.pci).collect::<Vec<_>>(),
        "missed": r.missed().map(|k| k.pci).collect::<Vec<_>>(),
        "unlisted": r.unlisted().map(|c| serde_json::json!({
            "pci": c.cell.cell_id,
            "confirmed_by": c.confirmation.label(),
            "carrier_offset_hz": offset_hz(c),
        })).collect::<Vec<_>>(),
        "cells": r.cells.iter().map(|c| serde_json::json!({
            "pci": c.cell.cell_id,
            "confirmed_by": c.confirmation.label(),
            "carrier_offset_hz": offset_hz(c),
            "offset_error_hz": r.known.iter().find(|k| k.pci == c.cell.cell_id).map(|k| offset_hz(c) - k.carrier_offset_hz),
            "mean_cn0_db_hz": r.cn0.get(&c.cell.cell_id),
            "pseudoranges": r.counts.get(&c.cell.cell_id).copied().unwrap_or(0),
        })).collect::<Vec<_>>(),
        "pairs": r.pairs.iter().map(|(a, b, s)| serde_json::json!({
            "pcis": [a, b],
            "epochs": s.epochs,
            "spread_m": s.spread_m,
            "reported_sigma_m": s.reported_m,
            "ratio": s.ratio(),
        })).collect::<Vec<_>>(),
    })
}

fn totals(reports: &[CaptureReport]) -> serde_json::Value {
    let known: usize = reports.iter().map(|r| r.known.len()).sum();
    let found: usize = reports.iter().map(|r| r.found().count()).sum();
    let unlisted: usize = reports.iter().map(|r| r.unlisted().count()).sum();
    let errors: Vec<f64> = reports
        .iter()
        .flat_map(|r| r.known.iter().filter_map(|k| offset_error(r, k)))
        .collect();
    let within = errors.iter().filter(|e| e.abs() <= 300.0).count();
    let ratios: Vec<f64> = reports
        .iter()
        .flat_map(|r| r.pairs.iter().map(|p| p.2.ratio()))
        .collect();
    let in_band = ratios.iter().filter(|q| (0.5..=2.0).contains(*q)).count();
    serde_json::json!({
        "known": known,
        "found": found,
        "unlisted": unlisted,
        "offsets_within_300_hz": within,
        "max_offset_error_hz": errors.iter().fold(0.0f64, |m, e| m.max(e.abs())),
        "pairs": ratios.len(),
        "pairs_within_0_5_to_2": in_band,
    })
}

fn render(reports: &[CaptureReport]) -> String {
    let mut t = Table::new(&[
        ("capture", Align::Left),
        ("found/known", Align::Right),
        ("missed", Align::Left),
        ("unlisted (confirmed by)", Align::Left),
        ("offset error Hz (PCI)", Align::Left),
        ("mean C/N0 dB-Hz (PCI)", Align::Left),
        ("sigma ratio (pair, epochs)", Align::Left),
    ]);
    for r in reports {
        let found = r.found().count();
        let missed: Vec<String> = r.missed().map(|k| k.pci.to_string()).collect();
        let unlisted: Vec<String> = r
            .unlisted()
            .map(|c| format!("{} ({})", c.cell.cell_id, c.confirmation.label()))
            .collect();
        let errors: Vec<String> = r
            .known
            .iter()
            .filter_map(|k| offset_error(r, k).map(|e| format!("{e:+.0} ({})", k.pci)))
            .collect();
        let cn0: Vec<String> = r
            .cells
            .iter()
            .map(|c| match r.cn0.get(&c.cell.cell_id) {
                Some(v) => format!("{v:.1} ({})", c.cell.cell_id),
                None => format!("- ({})", c.cell.cell_id),
            })
            .collect();
        let ratios: Vec<String> = r
            .pairs
            .iter()
            .map(|(a, b, s)| format!("{:.2} ({a}-{b}, {})", s.ratio(), s.epochs))
            .collect();
        let or_dash = |v: Vec<String>| {
            if v.is_empty() {
                "-".to_owned()
            } else {
                v.join(", ")
            }
        };
        t.row(vec![
            r.name.clone(),
            format!("{found}/{}", r.known.len()),
            or_dash(missed),
            or_dash(unlisted),
            or_dash(errors),
            or_dash(cn0),
            or_dash(ratios),
        ]);
    }
    let tot = totals(reports);
    format!(
        "{}\ntotal: {} of {} known cells found, {} unlisted cells confirmed, {} of {} offsets \
         within 300 Hz (largest error {:.0} Hz), {} of {} pair sigma ratios within 0.5-2\n",
        t.render(),
        tot["found"],
        tot["known"],
        tot["unlisted"],
        tot["offsets_within_300_hz"],
        tot["found"],
        tot["max_offset_error_hz"].as_f64().unwrap_or(0.0),
        tot["pairs_within_0_5_to_2"],
        tot["pairs"],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_cells_parse_and_bad_lines_are_named() {
        let ok = "file,pci,duplex,ports,n_rb,carrier_offset_hz\na,142,FDD,2,100,-41800.6\n";
        let k = parse_known(ok, Path::new("k.csv")).unwrap();
        assert_eq!(k.len(), 1);
        assert_eq!(k[0].pci, 142);
        assert_eq!(k[0].carrier_offset_hz, -41800.6);
        let bad = "file,pci,duplex,ports,n_rb,carrier_offset_hz\na,x,FDD,2,100,1\n";
        let e = format!("{:#}", parse_known(bad, Path::new("k.csv")).unwrap_err());
        assert!(e.contains("line 2") && e.contains("pci 'x'"), "{e}");
        let e = format!(
            "{:#}",
            parse_known("a,b\n", Path::new("k.csv")).unwrap_err()
        );
        assert!(e.contains("header"), "{e}");
    }

    #[test]
    fn pair_spread_recovers_a_known_noise_about_a_drift() {
        // Two cells with independent white errors of 3 m and 4 m on a common clock drift of
        // 50 m/s: the difference has sigma 5 m about a straight line.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut gauss = || {
            // Box-Muller over a xorshift generator (written here, not the code under test).
            let mut u = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let (u1, u2) = (u().max(1e-300), u());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        let n = 4000;
        let a: Vec<(f64, f64, f64)> = (0..n)
            .map(|i| {
                let t = i as f64 * 0.01;
                (t, 1000.0 + 50.0 * t + 3.0 * gauss(), 3.0)
            })
            .collect();
        let b: Vec<(f64, f64, f64)> = (0..n)
            .map(|i| {
                let t = i as f64 * 0.01 + 1e-6;
                (t, 200.0 - 7.0 * t + 4.0 * gauss(), 4.0)
            })
            .collect();
        let s = pair_spread(&a, &b, 4e-3).unwrap();
        assert_eq!(s.epochs, n);
        assert!((s.reported_m - 5.0).abs() < 1e-9, "{s:?}");
        // Sampling error of a standard deviation over 4000 epochs: 5 / sqrt(8000) = 0.056 m.
        assert!((s.spread_m - 5.0).abs() < 0.25, "{s:?}");
        assert!(pair_spread(&a[..3], &b, 4e-3).is_none());
        // Epochs further apart than the tolerance are not paired.
        let late: Vec<_> = b.iter().map(|&(t, p, s)| (t + 0.005, p, s)).collect();
        assert!(pair_spread(&a[..100], &late, 4e-3).is_none());
    }
}
