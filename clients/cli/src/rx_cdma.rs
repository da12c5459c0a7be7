//! `cellnav rx cdma INPUT`: runs the IS-95/cdma2000 receiver ([`cellnav_cdma::receiver`])
//! over a SigMF or raw IQ recording read in blocks, prints a table of the BTSs found and
//! writes the pseudoranges as CSV or JSON lines.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use cellnav_cdma::paging_message::SystemParametersMessage;
use cellnav_cdma::receiver::{PseudorangeMeasurement, Receiver, ReceiverConfig, ReceiverEvent};
use cellnav_cdma::short_code::{CHIP_RATE_HZ, SHORT_CODE_LENGTH};
use cellnav_cdma::sync_message::SyncChannelMessage;
use cellnav_dsp::resample::Resampler;
use cellnav_proto::ids::System;
use num_complex::Complex;

use crate::cli::{RxCdmaArgs, RxOutputFormat};
use crate::output::{Align, Table, print_stdout};
use crate::progress::EpochProgress;
use crate::recording::{InputFlags, Recording};
use crate::rx_publish::{Measurement, Publisher, ReceiverInfo};

/// Carrier assumed when neither the metadata nor `--center-frequency` gives one: US cellular
/// band class 0, CDMA channel 283 (the chapter's test network, 882.75 MHz).
const DEFAULT_CARRIER_HZ: f64 = 882.75e6;

/// What is known about one BTS.
#[derive(Debug, Default)]
struct BtsSummary {
    cn0_db_hz: f64,
    doppler_hz: f64,
    sync: Option<SyncChannelMessage>,
    spm: Option<SystemParametersMessage>,
    pseudoranges: usize,
}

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
                "pn_offset,sample_index,receive_time_ns,pseudorange_m,sigma_m,cn0_db_hz,\
                 doppler_hz,carrier_phase_cycles,lock_time_s"
            )
            .with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(sink)
    }

    fn write(&mut self, p: &PseudorangeMeasurement) -> Result<()> {
        let r = match self.format {
            RxOutputFormat::Csv => writeln!(
                self.out,
                "{},{},{},{:.4},{:.4},{:.2},{:.3},{:.4},{:.4}",
                p.pn_offset,
                p.sample_index,
                p.receive_time_ns,
                p.pseudorange_m,
                p.sigma_m,
                p.cn0_db_hz,
                p.doppler_hz,
                p.carrier_phase_cycles,
                p.lock_time_s
            ),
            RxOutputFormat::Jsonl => {
                let v = serde_json::json!({
                    "pn_offset": p.pn_offset,
                    "sample_index": p.sample_index,
                    "receive_time_ns": p.receive_time_ns,
                    "pseudorange_m": p.pseudorange_m,
                    "sigma_m": p.sigma_m,
                    "cn0_db_hz": p.cn0_db_hz,
                    "doppler_hz": p.doppler_hz,
                    "carrier_phase_cycles": p.carrier_phase_cycles,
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

fn record(
    events: Vec<ReceiverEvent>,
    bts: &mut BTreeMap<u16, BtsSummary>,
    sink: &mut Option<PseudorangeSink>,
    publisher: &mut Option<Publisher>,
    rate_hz: f64,
) -> Result<()> {
    for e in events {
        match e {
            ReceiverEvent::Acquired {
                pn_offset,
                doppler_hz,
                cn0_db_hz,
                ..
            } => {
                let b = bts.entry(pn_offset).or_default();
                b.cn0_db_hz = cn0_db_hz;
                b.doppler_hz = doppler_hz;
            }
            ReceiverEvent::SyncMessage {
                pn_offset, message, ..
            } => bts.entry(pn_offset).or_default().sync = Some(message),
            ReceiverEvent::SystemParameters {
                pn_offset, message, ..
            } => bts.entry(pn_offset).or_default().spm = Some(*message),
            ReceiverEvent::Pseudorange(p) => {
                let b = bts.entry(p.pn_offset).or_default();
                b.cn0_db_hz = p.cn0_db_hz;
                b.doppler_hz = p.doppler_hz;
                b.pseudoranges += 1;
                if let Some(s) = sink {
                    s.write(&p)?;
                }
                if let Some(publisher) = publisher {
                    publisher.push(Measurement {
                        code: p.pn_offset,
                        time_s: p.sample_index as f64 / rate_hz,
                        pseudorange_m: p.pseudorange_m,
                        sigma_m: p.sigma_m,
                        cn0_db_hz: p.cn0_db_hz,
                        doppler_hz: p.doppler_hz,
                        lock_time_s: p.lock_time_s,
                    });
                }
            }
            ReceiverEvent::LostLock { .. } => {}
        }
    }
    Ok(())
}

/// One BTS of `rx cdma --json`.
fn bts_json(pn: u16, b: &BtsSummary) -> serde_json::Value {
    let position = b.spm.as_ref().and_then(|m| {
        // BASE_LAT = BASE_LONG = 0: the BTS does not broadcast its position.
        (m.base_lat_qas() != 0 || m.base_long_qas() != 0)
            .then(|| (m.base_lat_deg(), m.base_long_deg()))
    });
    serde_json::json!({
        "pn_offset": pn,
        "cn0_db_hz": b.cn0_db_hz,
        "doppler_hz": b.doppler_hz,
        "sid": b.sync.as_ref().map(|m| m.sid),
        "nid": b.sync.as_ref().map(|m| m.nid),
        "base_id": b.spm.as_ref().map(|m| m.base_id()),
        "base_lat_deg": position.map(|p| p.0),
        "base_long_deg": position.map(|p| p.1),
        "pseudoranges": b.pseudoranges,
    })
}

fn table(bts: &BTreeMap<u16, BtsSummary>) -> String {
    let mut t = Table::new(&[
        ("PN", Align::Right),
        ("C/N0 dB-Hz", Align::Right),
        ("Doppler Hz", Align::Right),
        ("SID", Align::Right),
        ("NID", Align::Right),
        ("BASE_ID", Align::Right),
        ("BASE_LAT deg", Align::Right),
        ("BASE_LONG deg", Align::Right),
        ("pseudoranges", Align::Right),
    ]);
    let dash = || "-".to_owned();
    for (pn, b) in bts {
        let (sid, nid) = b
            .sync
            .as_ref()
            .map_or((dash(), dash()), |m| (m.sid.to_string(), m.nid.to_string()));
        let (base_id, lat, lon) = match &b.spm {
            None => (dash(), dash(), dash()),
            Some(m) => {
                // BASE_LAT = BASE_LONG = 0 is how a BTS that does not broadcast its position
                // fills the fields.
                let broadcast = m.base_lat_qas() != 0 || m.base_long_qas() != 0;
                (
                    m.base_id().to_string(),
                    if broadcast {
                        format!("{:.5}", m.base_lat_deg())
                    } else {
                        dash()
                    },
                    if broadcast {
                        format!("{:.5}", m.base_long_deg())
                    } else {
                        dash()
                    },
                )
            }
        };
        t.row(vec![
            pn.to_string(),
            format!("{:.1}", b.cn0_db_hz),
            format!("{:.1}", b.doppler_hz),
            sid,
            nid,
            base_id,
            lat,
            lon,
            b.pseudoranges.to_string(),
        ]);
    }
    t.render()
}

/// The receiver's rate for a recording at `fs`: `fs` itself when it is 2..=8 samples per
/// chip, else the largest such rate below it (2 chips per sample at least) reached by a
/// [`Resampler`], which must hit it exactly (a rate error would look like a clock drift).
fn receiver_rate(fs: f64) -> Result<(f64, Option<Resampler>)> {
    let spc = fs / CHIP_RATE_HZ;
    if (spc - spc.round()).abs() < 1e-9 && (2.0..=8.0).contains(&spc.round()) {
        return Ok((fs, None));
    }
    if fs < CHIP_RATE_HZ {
        bail!(
            "sample rate {fs} Hz is below the 1.2288 MHz chip rate: the CDMA signal does not fit"
        );
    }
    let target = spc.floor().clamp(2.0, 8.0) * CHIP_RATE_HZ;
    let r = Resampler::new(fs, target).with_context(|| format!("resampling {fs} Hz"))?;
    let (up, down) = r.ratio();
    if (r.output_rate_hz() / target - 1.0).abs() > 1e-9 {
        bail!(
            "sample rate {fs} Hz: the nearest resampling ratio {up}/{down} gives {} Hz, not \
             {target} Hz",
            r.output_rate_hz()
        );
    }
    eprintln!(
        "cellnav: note: resampling {fs} Hz to {target} Hz ({up}/{down}); pseudoranges carry the \
         filter's common delay of {:.1} input samples",
        r.delay_input_samples()
    );
    Ok((target, Some(r)))
}

/// Runs the receiver over the recording.
pub fn run(args: &RxCdmaArgs) -> Result<()> {
    let rec = Recording::open(&InputFlags {
        input: &args.input,
        format: args.format.as_deref(),
        sample_rate: args.sample_rate,
        center_frequency: args.center_frequency,
    })?;
    let d = rec.description;
    let carrier = if d.center_frequency_hz > 0.0 {
        d.center_frequency_hz
    } else {
        eprintln!(
            "cellnav: note: no centre frequency given; assuming {:.2} MHz for code aiding",
            DEFAULT_CARRIER_HZ / 1e6
        );
        DEFAULT_CARRIER_HZ
    };
    let (rate_hz, mut resampler) = receiver_rate(d.sample_rate_hz)?;
    let mut cfg = ReceiverConfig::new(rate_hz, carrier);
    cfg.pseudorange_rate_hz = args.rate;
    cfg.tracking.dll_bandwidth_hz = args.dll_bandwidth;
    let mut rx = Receiver::new(cfg).context("receiver settings")?;
    let mut sink = match &args.out {
        Some(p) => Some(PseudorangeSink::create(p, args.output_format)?),
        None => None,
    };
    let per_block = rx.samples_per_block() as u64;
    // Pseudoranges come every `round(1 / (rate T_sub))` code periods (the receiver's rule).
    let t_sub = SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ;
    let interval_s = (1.0 / (args.rate * t_sub)).round().max(1.0) * t_sub;
    let mut publisher = Publisher::start(
        &args.publish,
        &rec,
        ReceiverInfo {
            system: System::Cdma,
            carrier_hz: carrier,
            interval_s,
            period_m: SHORT_CODE_LENGTH as f64 * cellnav_cdma::tracking::SPEED_OF_LIGHT_M_S
                / CHIP_RATE_HZ,
        },
    )?;
    let total_blocks = (rec.samples as f64 * rate_hz / d.sample_rate_hz) as u64 / per_block;
    let progress = EpochProgress::new(!args.quiet, "rx cdma");
    let mut bts = BTreeMap::new();
    let mut resampled: Vec<Complex<f32>> = Vec::new();
    rec.for_each_block(|samples, _| {
        let events = match &mut resampler {
            None => rx.push(samples),
            Some(r) => {
                resampled.clear();
                r.process(samples, &mut resampled);
                rx.push(&resampled)
            }
        }
        .context("receiver")?;
        record(events, &mut bts, &mut sink, &mut publisher, rate_hz)?;
        if let Some(p) = &mut publisher {
            p.flush(rx.blocks_processed() as f64 * per_block as f64 / rate_hz)?;
        }
        progress.update(rx.blocks_processed() as usize, total_blocks as usize);
        Ok(())
    })?;
    progress.finish();
    if let Some(s) = sink {
        s.finish()?;
    }
    let published = match publisher {
        Some(p) => Some(p.finish()?),
        None => None,
    };
    let secs = rec.samples as f64 / d.sample_rate_hz;
    if args.json {
        let doc = serde_json::json!({
            "input": rec.data.display().to_string(),
            "samples": rec.samples,
            "sample_rate_hz": d.sample_rate_hz,
            "format": d.format.to_string(),
            "code_periods": rx.blocks_processed(),
            "bts": bts.iter().map(|(pn, b)| bts_json(*pn, b)).collect::<Vec<_>>(),
            "published": published,
        });
        return print_stdout(&format!("{doc:#}\n"));
    }
    let mut text = format!(
        "{}: {} samples ({secs:.2} s at {:.4} MHz, {}), {} code periods, {} BTS\n",
        rec.data.display(),
        rec.samples,
        d.sample_rate_hz / 1e6,
        d.format,
        rx.blocks_processed(),
        bts.len()
    );
    if rx.blocks_processed() == 0 {
        text.push_str("recording shorter than one 26.67 ms code period: nothing to search\n");
    }
    text.push_str(&table(&bts));
    if let Some(line) = published {
        text.push_str(&line);
    }
    print_stdout(&text)
}
