//! `cellnav rx lte INPUT`: runs the LTE receiver ([`cellnav_lte::receiver`]) over a SigMF or
//! raw IQ recording read in blocks, prints a table of the cells found (identity, duplex, CP,
//! C/N0, carrier offset, ports, MIB fields), then per cell with decoded system information its
//! PLMN (MCC-MNC), TAC, cell identity and SIB4 neighbour PCIs, and writes the pseudoranges as
//! CSV or JSON lines.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use cellnav_lte::frame::DuplexMode;
use cellnav_lte::mib::PhichDuration;
use cellnav_lte::ofdm::CyclicPrefix;
use cellnav_lte::pseudorange::SPEED_OF_LIGHT_M_S;
use cellnav_lte::receiver::{
    CellStatus, LteReceiver, PseudorangeEpoch, ReceiverConfig, ReceiverEvent,
};
use cellnav_lte::tracking::T_SUB_S;
use cellnav_proto::ids::System;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cli::{LteReceiverArgs, RxLteArgs, RxOutputFormat};
use crate::output::{Align, Table, print_stdout};
use crate::recording::{InputFlags, Recording};
use crate::rx_publish::{Measurement, Publisher, ReceiverInfo};

/// Pseudorange file writer.
struct PseudorangeSink {
    out: BufWriter<File>,
    format: RxOutputFormat,
    path: PathBuf,
}

impl PseudorangeSink {
    fn create(path: &Path, format: RxOutputFormat) -> Result<Self> {
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut sink = Self {
            out: BufWriter::new(file),
            format,
            path: path.to_owned(),
        };
        if format == RxOutputFormat::Csv {
            writeln!(
                sink.out,
                "pci,code_start_s,pseudorange_m,sigma_m,crs_pseudorange_m,crs_sigma_m,cn0_db_hz,\
                 doppler_hz,lock_time_s"
            )
            .with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(sink)
    }

    fn write(&mut self, p: &PseudorangeEpoch) -> Result<()> {
        let r = match self.format {
            RxOutputFormat::Csv => writeln!(
                self.out,
                "{},{:.12},{:.4},{:.4},{},{},{:.2},{:.3},{:.2}",
                p.cell_id,
                p.code_start_s,
                p.pseudorange_m,
                p.sigma_m,
                p.crs_pseudorange_m
                    .map_or(String::new(), |v| format!("{v:.4}")),
                p.crs_sigma_m.map_or(String::new(), |v| format!("{v:.4}")),
                p.cn0_db_hz,
                p.doppler_hz,
                p.lock_time_s
            ),
            RxOutputFormat::Jsonl => {
                let v = serde_json::json!({
                    "pci": p.cell_id,
                    "code_start_s": p.code_start_s,
                    "pseudorange_m": p.pseudorange_m,
                    "sigma_m": p.sigma_m,
                    "crs_pseudorange_m": p.crs_pseudorange_m,
                    "crs_sigma_m": p.crs_sigma_m,
                    "cn0_db_hz": p.cn0_db_hz,
                    "doppler_hz": p.doppler_hz,
                    "lock_time_s": p.lock_time_s,
                });
                writeln!(self.out, "{v}")
            }
        };
        r.with_context(|| format!("writing {}", self.path.display()))
    }

    fn finish(mut self) -> Result<()> {
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// Counts pseudoranges per cell, writes them, and notes losses on stderr.
fn record(
    events: Vec<ReceiverEvent>,
    counts: &mut BTreeMap<u16, usize>,
    sink: &mut Option<PseudorangeSink>,
    publisher: &mut Option<Publisher>,
) -> Result<()> {
    for e in events {
        match e {
            ReceiverEvent::Pseudorange(p) => {
                *counts.entry(p.cell_id).or_default() += 1;
                if let Some(s) = sink {
                    s.write(&p)?;
                }
                if let Some(publisher) = publisher {
                    // The SSS-loop pseudorange `c * frame start` and its eq. (41) sigma.
                    publisher.push(Measurement {
                        code: p.cell_id,
                        time_s: p.code_start_s,
                        pseudorange_m: p.pseudorange_m,
                        sigma_m: p.sigma_m,
                        cn0_db_hz: p.cn0_db_hz,
                        doppler_hz: p.doppler_hz,
                        lock_time_s: p.lock_time_s,
                    });
                }
            }
            ReceiverEvent::Lost {
                cell_id,
                time_s,
                reason,
            } => eprintln!("cellnav: note: PCI {cell_id} lost at {time_s:.3} s: {reason}"),
            ReceiverEvent::Unconfirmed { cell, confirmation } => eprintln!(
                "cellnav: note: PCI {} seen in its PSS/SSS (SSS {:.3} > {:.3} over {} half \
                 frames) but not confirmed (no MIB; CRS coherence {:.3} <= {:.3}): not reported",
                cell.cell_id,
                cell.sss_metric,
                cell.sss_threshold,
                cell.half_frames,
                confirmation.crs.coherence,
                confirmation.crs.threshold
            ),
            ReceiverEvent::Discontinuity { time_s, step_s } => eprintln!(
                "cellnav: note: the recording steps by {:+.2} us ({:+.1} samples at 1.92 Msps) \
                 near {time_s:.3} s (samples lost or repeated)",
                step_s * 1e6,
                step_s * 1.92e6
            ),
            ReceiverEvent::CellFound(_)
            | ReceiverEvent::Mib { .. }
            | ReceiverEvent::SystemInformation { .. } => {}
        }
    }
    Ok(())
}

fn table(rx: &LteReceiver, counts: &BTreeMap<u16, usize>) -> String {
    let mut t = Table::new(&[
        ("PCI", Align::Right),
        ("duplex", Align::Left),
        ("CP", Align::Left),
        ("C/N0(dB-Hz)", Align::Right),
        ("offset(Hz)", Align::Right),
        ("ports", Align::Right),
        ("PRB", Align::Right),
        ("PHICH", Align::Left),
        ("Ng", Align::Right),
        ("SFN", Align::Right),
        ("pseudoranges", Align::Right),
        ("CRS-rejected", Align::Right),
        ("confirmed", Align::Left),
        ("clock(ppm)", Align::Right),
        ("state", Align::Left),
    ]);
    let dash = || "-".to_owned();
    for c in rx.cells() {
        let m = c.mib.as_ref();
        t.row(vec![
            c.cell.cell_id.to_string(),
            match c.cell.duplex {
                DuplexMode::Fdd => "FDD",
                DuplexMode::Tdd => "TDD",
            }
            .to_owned(),
            match c.cell.cp {
                CyclicPrefix::Normal => "normal",
                CyclicPrefix::Extended => "extended",
            }
            .to_owned(),
            c.cn0_db_hz.map_or_else(dash, |v| format!("{v:.1}")),
            format!("{:.1}", c.doppler_hz),
            // Without a MIB, the CRS's findings, marked with a `*`.
            match (m, &c.crs) {
                (Some(m), _) => m.n_ports.to_string(),
                (None, Some(r)) if r.n_ports > 0 => format!("{}*", r.n_ports),
                _ => dash(),
            },
            match (m, c.crs.as_ref().and_then(|r| r.n_rb)) {
                (Some(m), _) => m.mib.bandwidth.n_rb().to_string(),
                (None, Some(n)) => format!("{n}*"),
                _ => dash(),
            },
            m.map_or_else(dash, |m| {
                match m.mib.phich_duration {
                    PhichDuration::Normal => "normal",
                    PhichDuration::Extended => "extended",
                }
                .to_owned()
            }),
            m.map_or_else(dash, |m| format!("{}", m.mib.phich_resource.ng())),
            m.map_or_else(dash, |m| m.sfn.to_string()),
            counts
                .get(&c.cell.cell_id)
                .copied()
                .unwrap_or(0)
                .to_string(),
            c.crs_rejected.to_string(),
            c.confirmation.label().to_owned(),
            format!("{:.2}", c.cell.sampling_offset_ppm),
            if c.tracking { "tracking" } else { "lost" }.to_owned(),
        ]);
    }
    t.render()
}

/// One cell of `rx lte --json`.
fn cell_json(c: &CellStatus, counts: &BTreeMap<u16, usize>, rate_hz: f64) -> serde_json::Value {
    let m = c.mib.as_ref();
    let si = c.system_information.as_ref();
    serde_json::json!({
        "pci": c.cell.cell_id,
        "duplex": match c.cell.duplex { DuplexMode::Fdd => "FDD", DuplexMode::Tdd => "TDD" },
        "cp": match c.cell.cp { CyclicPrefix::Normal => "normal", CyclicPrefix::Extended => "extended" },
        "ports": m.map(|m| m.n_ports).or_else(|| c.crs.as_ref().map(|r| r.n_ports).filter(|&n| n > 0)),
        "ports_from": if m.is_some() { Some("MIB") } else if c.crs.is_some() { Some("CRS") } else { None },
        "n_rb": m.map(|m| m.mib.bandwidth.n_rb()).or_else(|| c.crs.as_ref().and_then(|r| r.n_rb)),
        "mib": m.map(|m| serde_json::json!({
            "n_rb": m.mib.bandwidth.n_rb(),
            "phich_duration": match m.mib.phich_duration {
                PhichDuration::Normal => "normal",
                PhichDuration::Extended => "extended",
            },
            "phich_ng": m.mib.phich_resource.ng(),
            "sfn": m.sfn,
            "n_ports": m.n_ports,
        })),
        "carrier_offset_hz": c.doppler_hz,
        "acquisition_offset_hz": c.cell.cfo_hz,
        "sampling_offset_ppm": c.cell.sampling_offset_ppm,
        "cn0_db_hz": c.cn0_db_hz,
        "confirmed_by": c.confirmation.label(),
        "crs_coherence": c.confirmation.crs.coherence,
        "crs_threshold": c.confirmation.crs.threshold,
        "sss_metric": c.cell.sss_metric,
        "sss_threshold": c.cell.sss_threshold,
        "half_frames": c.cell.half_frames,
        "first_frame_s": c.cell.frame_start as f64 / rate_hz,
        "pseudoranges": counts.get(&c.cell.cell_id).copied().unwrap_or(0),
        "crs_rejected": c.crs_rejected,
        "state": if c.tracking { "tracking" } else { "lost" },
        "plmns": si.map(|s| s.plmns()),
        "tac": si.map(|s| s.sib1.tac),
        "cell_identity": si.map(|s| s.sib1.cell_identity),
        "tdd_config": si.and_then(|s| s.sib1.tdd_config).map(|t| serde_json::json!({
            "subframe_assignment": t.subframe_assignment,
            "special_subframe_patterns": t.special_subframe_patterns,
        })),
    })
}

/// One line per cell whose SIB1 decoded: PLMN, TAC, cell identity, SIB4 neighbours.
fn system_information(rx: &LteReceiver) -> String {
    let mut out = String::new();
    for c in rx.cells() {
        let Some(si) = &c.system_information else {
            continue;
        };
        let neighbours = match &si.sib4 {
            Some(_) => {
                let ids: Vec<String> = si.neighbour_pcis().iter().map(|p| p.to_string()).collect();
                if ids.is_empty() {
                    "none".to_owned()
                } else {
                    ids.join(" ")
                }
            }
            None if si.sib1.sib4_location().is_some() => "SIB4 not decoded".to_owned(),
            None => "no SIB4 scheduled".to_owned(),
        };
        // TS 36.331 §6.3.8 tdd-Config: subframe assignment sa0..sa6 (TS 36.211 Table 4.2-2),
        // special subframe pattern ssp0..ssp8 (Table 4.2-1).
        let tdd = si.sib1.tdd_config.map_or_else(String::new, |t| {
            format!(
                ", TDD configuration {} (special subframes {})",
                t.subframe_assignment, t.special_subframe_patterns
            )
        });
        out.push_str(&format!(
            "PCI {}: PLMN {}, TAC {}, cell identity {} ({:#09x}){tdd}, SIB4 neighbours: {}\n",
            c.cell.cell_id,
            si.plmns().join(" "),
            si.sib1.tac,
            si.sib1.cell_identity,
            si.sib1.cell_identity,
            neighbours
        ));
    }
    out
}

/// A byte-count progress bar on stderr, hidden when not wanted or not a terminal.
fn progress(visible: bool, total_bytes: u64) -> ProgressBar {
    if !(visible && std::io::stderr().is_terminal()) {
        return ProgressBar::hidden();
    }
    let style = ProgressStyle::with_template(
        "rx lte [{bar:40.cyan/blue}] {bytes}/{total_bytes} ({elapsed}, eta {eta})",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    ProgressBar::with_draw_target(Some(total_bytes), ProgressDrawTarget::stderr()).with_style(style)
}

/// The receiver of `rx lte` (and `rx lte-report`) for a recording at `rate_hz` tuned to
/// `center_hz` (0: unknown): a scanner's search, every half frame of the first
/// `search_time_s` combined, every cell on the carrier, each confirmed by its MIB or CRS.
pub fn scanner_config(
    rate_hz: f64,
    center_hz: f64,
    s: &LteReceiverArgs,
    neighbours: &[u16],
) -> ReceiverConfig {
    let mut cfg = ReceiverConfig::new(rate_hz);
    cfg.pseudorange_rate_hz = s.rate;
    cfg.tracking.dll_bandwidth_hz = s.dll_bandwidth;
    cfg.tracking.carrier_hz = (center_hz > 0.0).then_some(center_hz);
    cfg.neighbour_pcis = neighbours.to_vec();
    cfg.scan = true;
    cfg.search.max_cfo_hz = s.max_cfo;
    cfg.search.max_search_s = s.search_time;
    cfg.search.p_false_alarm = s.false_alarm;
    cfg
}

/// Runs the receiver over the recording.
pub fn run(args: &RxLteArgs) -> Result<()> {
    let rec = Recording::open(&InputFlags {
        input: &args.input,
        format: args.format.as_deref(),
        sample_rate: args.sample_rate,
        center_frequency: args.center_frequency,
    })?;
    let d = rec.description;
    if d.sample_rate_hz < 1.92e6 {
        bail!(
            "sample rate {} Hz is below 1.92 Msps: the 1.4 MHz LTE synchronisation band does \
             not fit",
            d.sample_rate_hz
        );
    }
    let cfg = scanner_config(
        d.sample_rate_hz,
        d.center_frequency_hz,
        &args.receiver,
        &args.neighbours,
    );
    let mut rx = LteReceiver::new(cfg).context("receiver settings")?;
    if rx.processing_rate_hz() != d.sample_rate_hz {
        eprintln!(
            "cellnav: note: resampling {} Hz to {} Hz (chapter Table 4); pseudoranges carry the \
             filter's common delay",
            d.sample_rate_hz,
            rx.processing_rate_hz()
        );
    }
    let mut sink = match &args.out {
        Some(p) => Some(PseudorangeSink::create(p, args.output_format)?),
        None => None,
    };
    // One pseudorange per cell every `round(1 / (rate T_frame))` frames (the receiver's
    // rule); the ambiguity is the 10 ms frame.
    let every = ((1.0 / T_SUB_S) / args.receiver.rate).round().max(1.0);
    let mut publisher = Publisher::start(
        &args.publish,
        &rec,
        ReceiverInfo {
            system: System::Lte,
            carrier_hz: d.center_frequency_hz,
            interval_s: every * T_SUB_S,
            period_m: SPEED_OF_LIGHT_M_S * T_SUB_S,
        },
    )?;
    let bar = progress(!args.quiet, rec.bytes);
    let mut counts = BTreeMap::new();
    let mut pushed = 0u64;
    rec.for_each_block(|samples, read| {
        record(
            rx.push(samples).context("receiver")?,
            &mut counts,
            &mut sink,
            &mut publisher,
        )?;
        pushed += samples.len() as u64;
        if let Some(p) = &mut publisher {
            p.flush(pushed as f64 / d.sample_rate_hz)?;
        }
        bar.set_position(read);
        Ok(())
    })?;
    record(
        rx.finish().context("receiver")?,
        &mut counts,
        &mut sink,
        &mut publisher,
    )?;
    bar.finish_and_clear();
    if let Some(s) = sink {
        s.finish()?;
    }
    let published = match publisher {
        Some(p) => Some(p.finish()?),
        None => None,
    };
    let secs = rec.samples as f64 / d.sample_rate_hz;
    let cells = rx.cells();
    if args.json {
        let doc = serde_json::json!({
            "input": rec.data.display().to_string(),
            "samples": rec.samples,
            "sample_rate_hz": d.sample_rate_hz,
            "center_frequency_hz": d.center_frequency_hz,
            "format": d.format.to_string(),
            "cells": cells.iter().map(|c| cell_json(c, &counts, rx.processing_rate_hz())).collect::<Vec<_>>(),
            "search_error": if cells.is_empty() {
                rx.last_search_error().map(|e| e.to_string())
            } else {
                None
            },
            "published": published,
        });
        return print_stdout(&format!("{doc:#}\n"));
    }
    let mut text = format!(
        "{}: {} samples ({:.2} ms at {:.4} Msps, {}), {} cell(s)\n",
        rec.data.display(),
        rec.samples,
        secs * 1e3,
        d.sample_rate_hz / 1e6,
        d.format,
        cells.len()
    );
    if cells.is_empty() {
        let why = rx
            .last_search_error()
            .map_or_else(|| "recording too short".to_owned(), |e| e.to_string());
        text.push_str(&format!("no LTE cell found: {why}\n"));
    }
    text.push_str(&table(&rx, &counts));
    text.push_str(&system_information(&rx));
    if cells.iter().any(|c| c.mib.is_none() && c.crs.is_some()) {
        text.push_str("* from the cell-specific reference signals (no MIB decoded)\n");
    }
    if let Some(line) = published {
        text.push_str(&line);
    }
    print_stdout(&text)
}
