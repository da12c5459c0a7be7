//! [`LteReceiver`], the streaming receiver that drives the other stages of
//! [`crate::receiver`] (see there).

use crate::cell_search::{CellSearchConfig, CellSearchResult, decode_mib};
use crate::cfo::mix;
use crate::cfo_alias::cfo_alias;
use crate::channel::CrsSmoother;
use crate::channel::{Channel, track};
use crate::crs_detect::{CrsPresence, crs_presence, detect_from_crs};
use crate::error::{LteError, invalid};
use crate::events::{CellStatus, Confirmation, ReceiverConfig, ReceiverEvent};
use crate::frame::{FrameTiming, pss_symbols};
use crate::known_sss::refine_frame_start_by_sss;
use crate::numerology::{Bandwidth, SUBCARRIER_SPACING_HZ};
use crate::scan::{ScanContext, ScanOutcome, scan_cells};
use crate::si_receiver::{SiState, decode_si};
use crate::sync_cancel::{SyncCanceller, SyncInterferer};
use crate::tracking::{SssTracker, T_SUB_S};
use cellnav_dsp::resample::Resampler;
use num_complex::Complex32;

/// A cell a search found: the cell, whether it was searched for by identity or by the scan
/// (its frame start then refined from its own SSS), and the scan's CRS evidence for it.
type Found = (CellSearchResult, bool, Option<CrsPresence>);

/// The receiver. Feed it with [`LteReceiver::push`], end with [`LteReceiver::finish`].
#[derive(Debug)]
pub struct LteReceiver {
    cfg: ReceiverConfig,
    fft_size: usize,
    rate_hz: f64,
    resampler: Option<Resampler>,
    buf: Vec<Complex32>,
    base: usize,
    channels: Vec<Channel>,
    last_search_end: Option<usize>,
    last_search_error: Option<LteError>,
    epochs_per_output: usize,
    /// SI decoding of the first cell.
    si: SiState,
    /// Neighbour PCIs from SIB4 (searched for like configured ones).
    si_neighbours: Vec<u16>,
    /// A search is due as soon as the buffer allows (new SIB4 neighbours).
    search_now: bool,
}

/// The single-window search of [`crate::cell_search`] for a stretch too short to scan.
fn single_window(
    x: &[Complex32],
    fft_size: usize,
    cfg: &CellSearchConfig,
    only: Option<&[u16]>,
) -> Result<Vec<CellSearchResult>, LteError> {
    match only {
        None => Ok(vec![crate::cell_search::search_cell(x, fft_size, cfg)?]),
        Some(ids) => Ok(ids
            .iter()
            .filter_map(|&p| crate::cell_search::search_known_cell(x, fft_size, cfg, p, &[]).ok())
            .collect()),
    }
}

/// Samples looked at per search: two frames for the PSS/SSS plus one for a whole subframe 0.
const SEARCH_FRAMES: usize = 3;

fn dsp(e: cellnav_dsp::DspError) -> LteError {
    LteError::Dsp(e.to_string())
}

impl LteReceiver {
    /// A receiver for `cfg` (errors name the bad field).
    pub fn new(cfg: ReceiverConfig) -> Result<Self, LteError> {
        let fs = cfg.sample_rate_hz;
        if !(fs.is_finite() && fs >= 1.92e6 * (1.0 - 1e-9)) {
            return Err(invalid("sample_rate_hz", fs, "finite and >= 1.92 Msps"));
        }
        if !(cfg.pseudorange_rate_hz > 0.0 && cfg.pseudorange_rate_hz <= 1.0 / T_SUB_S) {
            return Err(invalid(
                "pseudorange_rate_hz",
                cfg.pseudorange_rate_hz,
                "0 < rate <= 100 Hz",
            ));
        }
        if !(cfg.crs_smoothing_s.is_finite() && cfg.crs_smoothing_s >= 0.0) {
            return Err(invalid(
                "crs_smoothing_s",
                cfg.crs_smoothing_s,
                "finite and >= 0",
            ));
        }
        if !(cfg.si_decode_s.is_finite() && cfg.si_decode_s >= 0.0) {
            return Err(invalid("si_decode_s", cfg.si_decode_s, "finite and >= 0"));
        }
        if let Some(&p) = cfg.neighbour_pcis.iter().find(|&&p| p > 503) {
            return Err(invalid("neighbour_pcis", p, "0..=503"));
        }
        // Table 4 rates, narrowest first; the first one at or above the input rate.
        let table: Vec<usize> = Bandwidth::ALL.iter().map(|b| b.fft_size()).collect();
        let exact = table
            .iter()
            .find(|&&n| (n as f64 * SUBCARRIER_SPACING_HZ - fs).abs() < 1e-6 * fs);
        let (fft_size, resampler) = match exact {
            Some(&n) => (n, None),
            None => {
                let n = table
                    .iter()
                    .copied()
                    .find(|&n| n as f64 * SUBCARRIER_SPACING_HZ > fs)
                    .unwrap_or(2048);
                let r = Resampler::new(fs, n as f64 * SUBCARRIER_SPACING_HZ).map_err(dsp)?;
                (n, Some(r))
            }
        };
        let epochs_per_output = ((1.0 / T_SUB_S) / cfg.pseudorange_rate_hz).round().max(1.0);
        Ok(Self {
            fft_size,
            rate_hz: fft_size as f64 * SUBCARRIER_SPACING_HZ,
            resampler,
            buf: Vec::new(),
            base: 0,
            channels: Vec::new(),
            last_search_end: None,
            last_search_error: None,
            epochs_per_output: epochs_per_output as usize,
            si: SiState::default(),
            si_neighbours: Vec::new(),
            search_now: false,
            cfg,
        })
    }

    /// FFT size of the processing rate (chapter Table 4).
    pub fn fft_size(&self) -> usize {
        self.fft_size
    }

    /// Processing sample rate, Hz.
    pub fn processing_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Every cell found so far, in the order found.
    pub fn cells(&self) -> Vec<CellStatus> {
        self.channels.iter().map(|c| c.status.clone()).collect()
    }

    /// Why the last search failed, if it did.
    pub fn last_search_error(&self) -> Option<&LteError> {
        self.last_search_error.as_ref()
    }

    /// Processes one block of input samples.
    pub fn push(&mut self, block: &[Complex32]) -> Result<Vec<ReceiverEvent>, LteError> {
        match self.resampler.as_mut() {
            Some(r) => {
                r.process(block, &mut self.buf);
            }
            None => self.buf.extend_from_slice(block),
        }
        self.step(false)
    }

    /// Processes what is left (a short recording is searched here as a whole).
    pub fn finish(&mut self) -> Result<Vec<ReceiverEvent>, LteError> {
        self.step(true)
    }

    /// Configured and SIB4 neighbours, and cells lost, not tracked now: searched for by
    /// identity.
    fn missing_neighbours(&self) -> Vec<u16> {
        let lost = self
            .channels
            .iter()
            .filter(|c| !c.status.tracking)
            .map(|c| &c.status.cell.cell_id);
        let mut out: Vec<u16> = Vec::new();
        for &p in self
            .cfg
            .neighbour_pcis
            .iter()
            .chain(&self.si_neighbours)
            .chain(lost)
        {
            if !out.contains(&p) && !self.is_tracked(p) {
                out.push(p);
            }
        }
        out
    }

    fn is_tracked(&self, cell_id: u16) -> bool {
        self.channels
            .iter()
            .any(|c| c.status.tracking && c.status.cell.cell_id == cell_id)
    }

    /// No cell tracked (none found yet, or every one lost): the blind search is due.
    fn none_tracked(&self) -> bool {
        !self.channels.iter().any(|c| c.status.tracking)
    }

    /// No cell tracked, or a configured / SIB4 neighbour or a lost cell not tracked now.
    fn cells_missing(&self) -> bool {
        self.none_tracked() || !self.missing_neighbours().is_empty()
    }

    fn frame_len(&self) -> usize {
        self.fft_size * 150
    }

    fn step(&mut self, last: bool) -> Result<Vec<ReceiverEvent>, LteError> {
        let mut events = Vec::new();
        let search_len = self.search_len();
        let end = self.base + self.buf.len();
        let full = self.buf.len() >= search_len;
        let due = match self.last_search_end {
            None => full || last,
            Some(prev) => {
                let missing = self.cells_missing();
                // Without a cell, slide by a frame (by the whole stretch for the scan, which
                // combines all of it); with one, retry neighbours now and then.
                let interval = if self.none_tracked() {
                    if self.cfg.scan {
                        search_len
                    } else {
                        self.frame_len()
                    }
                } else {
                    ((self.cfg.research_interval_s * self.rate_hz) as usize).max(search_len)
                };
                missing
                    && ((full && (end >= prev + interval || self.search_now))
                        || (last && end > prev))
            }
        };
        if due && !self.buf.is_empty() {
            self.last_search_end = Some(end);
            self.search_now = false;
            self.search(&mut events)?;
        }
        let interferers = self.interferers();
        for i in 0..self.channels.len() {
            if !self.channels[i].status.tracking {
                continue;
            }
            let others = match &interferers {
                Some(all) => {
                    let rest: Vec<SyncInterferer> = all
                        .iter()
                        .filter(|(j, _)| *j != i)
                        .map(|(_, c)| c.clone())
                        .collect();
                    Some(SyncCanceller::new(self.fft_size, &rest)?)
                }
                None => None,
            };
            track(
                &mut self.channels[i],
                &self.buf,
                self.base,
                &self.cfg,
                self.epochs_per_output,
                others.as_ref(),
                &mut events,
            )?;
        }
        self.system_information(&mut events);
        // Keep what the next tracking epochs (from a slot before the next frame start) and,
        // while cells are missing, the next search need.
        let mut keep = if self.cells_missing() {
            end.saturating_sub(search_len)
        } else {
            end
        };
        for ch in self.channels.iter().filter(|c| c.status.tracking) {
            let next = (ch.tracker.frame_start_s() * self.rate_hz) as usize;
            keep = keep.min(next.saturating_sub(self.frame_len() / 20));
        }
        if let Some(n) = self.si.needs_from().filter(|_| !self.channels.is_empty()) {
            keep = keep.min((n - self.frame_len() as i64 / 20).max(0) as usize);
        }
        // Drop the dead prefix only once it outgrows what is kept: amortised O(1) per sample.
        if keep > self.base && keep - self.base >= self.buf.len() / 2 {
            self.buf.drain(..keep - self.base);
            self.base = keep;
        }
        Ok(events)
    }

    /// The tracked cells whose sync symbols are cancelled ([`ReceiverConfig::cancel_sync`]),
    /// with their channel index; `None` when cancellation is off.
    fn interferers(&self) -> Option<Vec<(usize, SyncInterferer)>> {
        self.cfg.cancel_sync.then(|| {
            self.channels
                .iter()
                .enumerate()
                .filter(|(_, c)| c.status.tracking && c.epochs > 0)
                .map(|(i, c)| (i, c.tracker.as_interferer()))
                .collect()
        })
    }

    /// Samples one search looks at: the configured search stretch, at least two frames for
    /// the PSS/SSS plus one for a whole subframe 0.
    fn search_len(&self) -> usize {
        ((self.cfg.search.max_search_s * self.rate_hz) as usize)
            .max(SEARCH_FRAMES * self.frame_len())
    }

    fn search(&mut self, events: &mut Vec<ReceiverEvent>) -> Result<(), LteError> {
        let len = self.search_len().min(self.buf.len());
        let s0 = self.base + self.buf.len() - len;
        // The stretch searched, without the sync symbols of the cells already tracked (the
        // scan cancels them itself, at its own rate).
        let interferers: Vec<SyncInterferer> = self
            .interferers()
            .unwrap_or_default()
            .into_iter()
            .map(|(_, c)| c)
            .collect();
        let mut x = self.buf[self.buf.len() - len..].to_vec();
        if !interferers.is_empty() && !self.cfg.scan {
            SyncCanceller::new(self.fft_size, &interferers)?.cancel(&mut x, s0)?;
        }
        let x = &x[..];
        // The tracked cells, timed from the stretch's start, are cancelled before the scan.
        let t0 = s0 as f64 / self.rate_hz;
        let tracked: Vec<SyncInterferer> = interferers
            .into_iter()
            .map(|mut c| {
                c.frame_start_s -= t0;
                c
            })
            .collect();
        let known_cfos: Vec<f64> = self
            .channels
            .iter()
            .filter(|c| c.status.tracking)
            .map(|c| c.tracker.doppler_hz())
            .collect();
        let missing = self.missing_neighbours();
        let found = if self.cfg.scan {
            self.scanned(x, t0, &tracked, &known_cfos, &missing, events)
        } else {
            self.single_window_cells(x, s0, !tracked.is_empty(), &missing)
        };
        for (cell, by_identity, crs) in found {
            self.start_channel(x, cell, by_identity, crs, s0, events)?;
        }
        Ok(())
    }

    /// The cells [`scan_cells`] finds in `x` (blindly, then the named ones not tracked),
    /// the tracked cells `tracked` cancelled; the ones the CRS refused become
    /// [`ReceiverEvent::Unconfirmed`].
    fn scanned(
        &mut self,
        x: &[Complex32],
        t0: f64,
        tracked: &[SyncInterferer],
        known_cfos: &[f64],
        missing: &[u16],
        events: &mut Vec<ReceiverEvent>,
    ) -> Vec<Found> {
        // A blind scan (for cells nobody named), then one for the named cells not tracked
        // (their identities known: fewer hypotheses, a lower threshold).
        let mut targets: Vec<Option<&[u16]>> = vec![None];
        if !missing.is_empty() {
            targets.push(Some(missing));
        }
        let mut found: Vec<Found> = Vec::new();
        for only in targets {
            let ctx = ScanContext {
                carrier_hz: self.cfg.tracking.carrier_hz,
                only,
                known_cfos_hz: known_cfos,
            };
            let scanned = match scan_cells(x, self.fft_size, &self.cfg.search, &ctx, tracked) {
                // Shorter than a half frame and a symbol (a 5 ms recording): one window.
                Err(LteError::NotEnoughSamples { .. }) => {
                    single_window(x, self.fft_size, &self.cfg.search, only).map(|cells| {
                        ScanOutcome {
                            cells,
                            crs: Vec::new(),
                            rejected: Vec::new(),
                            discontinuities: Vec::new(),
                        }
                    })
                }
                other => other,
            };
            match scanned {
                Ok(outcome) => {
                    if outcome.cells.is_empty() {
                        // Why nothing was found: no sync signal passed, or the CRS refused
                        // what did (the strongest refused one named).
                        let best = outcome
                            .rejected
                            .iter()
                            .max_by(|a, b| a.1.coherence.total_cmp(&b.1.coherence));
                        self.last_search_error = Some(LteError::NoCellDetected {
                            signal: match best {
                                None => "PSS + SSS over every half frame searched",
                                Some(_) => "CRS (confirming the cells the PSS + SSS showed)",
                            },
                            metric: best.map_or(0.0, |b| b.1.coherence),
                            threshold: best.map_or(0.0, |b| b.1.threshold),
                        });
                    }
                    // Each stretch is searched once per target: its steps once.
                    if only.is_none() {
                        for &(t, step_s) in &outcome.discontinuities {
                            events.push(ReceiverEvent::Discontinuity {
                                time_s: t0 + t,
                                step_s,
                            });
                        }
                    }
                    for (cell, crs) in outcome.rejected {
                        events.push(ReceiverEvent::Unconfirmed {
                            cell,
                            confirmation: Confirmation {
                                mib_crc: false,
                                crs,
                            },
                        });
                    }
                    let crs = outcome
                        .crs
                        .into_iter()
                        .map(Some)
                        .chain(std::iter::repeat(None));
                    for (c, crs) in outcome.cells.into_iter().zip(crs) {
                        if !self.is_tracked(c.cell_id)
                            && !found.iter().any(|(f, ..)| f.cell_id == c.cell_id)
                        {
                            found.push((c, true, crs));
                        }
                    }
                }
                Err(e) => self.last_search_error = Some(e),
            }
        }
        found
    }

    /// The single-window search of [`crate::cell_search`]: the strongest cell when none is
    /// tracked, then each named cell not tracked by identity, with the PSS lags of the cells
    /// tracked kept out when their sync symbols are still in `x` (`cleaned` false).
    fn single_window_cells(
        &mut self,
        x: &[Complex32],
        s0: usize,
        cleaned: bool,
        missing: &[u16],
    ) -> Vec<Found> {
        let half = self.frame_len() / 2;
        let known: Vec<usize> = self
            .channels
            .iter()
            .filter(|c| !cleaned && c.status.tracking)
            .map(|c| {
                let f = (c.tracker.frame_start_s() * self.rate_hz).round() as i64;
                let pss = FrameTiming::new(self.fft_size, c.status.cell.cp)
                    .map(|t| t.useful_start(pss_symbols(c.status.cell.duplex, c.status.cell.cp)[0]))
                    .unwrap_or(0) as i64;
                (f + pss - s0 as i64).rem_euclid(half as i64) as usize
            })
            .collect();
        let mut targets: Vec<Option<u16>> = Vec::new();
        if self.none_tracked() {
            targets.push(None);
        }
        targets.extend(missing.iter().copied().map(Some));
        let mut found = Vec::new();
        for target in targets {
            let r = match target {
                None => crate::cell_search::search_cell(x, self.fft_size, &self.cfg.search),
                Some(p) => crate::cell_search::search_known_cell(
                    x,
                    self.fft_size,
                    &self.cfg.search,
                    p,
                    &known,
                ),
            };
            match r {
                Ok(c)
                    if !self.is_tracked(c.cell_id)
                        && !found.iter().any(|(f, ..): &Found| f.cell_id == c.cell_id) =>
                {
                    found.push((c, target.is_some(), None));
                }
                Ok(_) => {}
                Err(e) => self.last_search_error = Some(e),
            }
        }
        found
    }

    /// Confirms a cell the scan found in the stretch from stream sample `s0` (its MIB CRC,
    /// else its CRS: the scan's evidence `scan_crs` when it confirmed the cell, read across
    /// the recording's steps, else tested here) and starts its channel; an unconfirmed one is
    /// noted and dropped.
    fn start_channel(
        &mut self,
        x: &[Complex32],
        cell: CellSearchResult,
        refine_timing: bool,
        scan_crs: Option<CrsPresence>,
        s0: usize,
        events: &mut Vec<ReceiverEvent>,
    ) -> Result<(), LteError> {
        let mut cell = cell;
        // A cell found by identity or by the scan: its frame start from its own SSS, not the
        // PSS lag (which a same-root cell can lend it), over the first three frames (a
        // sampling offset moves later ones).
        if refine_timing {
            let head = &x[..x.len().min(SEARCH_FRAMES * self.frame_len())];
            cell.frame_start = refine_frame_start_by_sss(head, self.fft_size, &cell)?;
        }
        // The n x 100 Hz alias of its offset from its CRS (another cell's CP can bias the
        // acquisition's choice by hundreds of Hz; the loops cannot see it).
        if let Some(a) = cfo_alias(x, self.fft_size, &cell)? {
            cell.cfo_hz += a.shift_hz;
        }
        let mib = decode_mib(x, self.fft_size, &cell).ok();
        let y = mix(x, -cell.cfo_hz, self.rate_hz);
        let presence = match scan_crs.filter(CrsPresence::confirmed) {
            Some(p) => p,
            None => crs_presence(
                &y,
                cell.frame_start,
                cell.sampling_offset_ppm * 1e-6,
                self.fft_size,
                cell.cell_id,
                cell.duplex,
                cell.cp,
                self.cfg.search.p_false_alarm,
            )?,
        };
        let confirmation = Confirmation {
            mib_crc: mib.is_some(),
            crs: presence,
        };
        // The single-window search (the library default) keeps every cell it finds, as it
        // always has; the scan reports only confirmed ones.
        if self.cfg.scan && !confirmation.confirmed() {
            self.last_search_error = Some(LteError::NoCellDetected {
                signal: "CRS (confirming a cell found by its PSS/SSS)",
                metric: presence.coherence,
                threshold: presence.threshold,
            });
            events.push(ReceiverEvent::Unconfirmed {
                cell: cell.clone(),
                confirmation,
            });
            return Ok(());
        }
        let crs = match mib {
            Some(_) => None,
            None => {
                detect_from_crs(&y, cell.frame_start, self.fft_size, cell.cell_id, cell.cp).ok()
            }
        };
        let mut abs = cell.clone();
        abs.pss_sample += s0;
        abs.frame_start += s0 as i64;
        let fft_rb = Bandwidth::ALL
            .iter()
            .find(|b| b.fft_size() == self.fft_size)
            .map_or(6, |b| b.n_rb());
        let n_rb = mib
            .as_ref()
            .map_or(6, |m| m.mib.bandwidth.n_rb())
            .min(fft_rb);
        let tracker = SssTracker::new(&abs, self.fft_size, self.cfg.tracking.clone())?;
        events.push(ReceiverEvent::CellFound(abs.clone()));
        if let Some(d) = &mib {
            events.push(ReceiverEvent::Mib {
                cell_id: abs.cell_id,
                decode: d.clone(),
            });
        }
        // A lost cell found again takes its old channel's place (the first cell stays
        // first, for its SI) and keeps its system information.
        let lost = self
            .channels
            .iter()
            .position(|c| c.status.cell.cell_id == abs.cell_id);
        let system_information =
            lost.and_then(|i| self.channels[i].status.system_information.clone());
        let channel = Channel {
            status: CellStatus {
                doppler_hz: abs.cfo_hz,
                cell: abs,
                mib,
                crs,
                confirmation,
                cn0_db_hz: None,
                lock_time_s: 0.0,
                tracking: true,
                system_information,
                crs_rejected: 0,
            },
            tracker,
            epochs: 0,
            low_epochs: 0,
            n_rb,
            crs: CrsSmoother::default(),
            last_output: None,
        };
        match lost {
            Some(i) => self.channels[i] = channel,
            None => self.channels.push(channel),
        }
        Ok(())
    }

    /// SI decoding of the first cell (after its MIB) over the subframes the buffer holds.
    fn system_information(&mut self, events: &mut Vec<ReceiverEvent>) {
        let Some(ch) = self.channels.first_mut() else {
            return;
        };
        if self.cfg.si_decode_s <= 0.0 || !ch.status.tracking {
            return;
        }
        let max_subframes = (self.cfg.si_decode_s * 1e3).ceil() as usize;
        let Some(info) = decode_si(
            &mut self.si,
            ch,
            &self.buf,
            self.base,
            self.rate_hz,
            max_subframes,
        ) else {
            return;
        };
        ch.status.system_information = Some(info.clone());
        let cell_id = ch.status.cell.cell_id;
        for p in info.neighbour_pcis() {
            if p != cell_id && p <= 503 && !self.si_neighbours.contains(&p) {
                self.si_neighbours.push(p);
                self.search_now = true;
            }
        }
        events.push(ReceiverEvent::SystemInformation { cell_id, info });
    }
}
