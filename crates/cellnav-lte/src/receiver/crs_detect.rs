//! What the CRS alone reveals, without the PBCH: the number of antenna ports (ports whose
//! pilots form a smooth channel, see `channel_estimate`) and the transmission bandwidth (the
//! widest standard bandwidth whose outermost resource blocks still carry port-0 CRS). Useful
//! when a capture is too short for the PBCH (it needs slot 1 of subframe 0), and as a check
//! on the MIB.

use crate::channel_estimate::{GridSymbol, estimate_channels};
use crate::crs::crs_elements;
use crate::error::LteError;
use crate::frame::{DuplexMode, SymbolIndex};
use crate::ofdm::{Bandwidth, CyclicPrefix, Ofdm};
use num_complex::Complex32;

/// Coherence above which a port (or a band edge) is declared present. Pilots that are data or
/// noise give a coherence about `1/sqrt(pairs)` (0.2 with the 22 pairs of two 6-RB symbols);
/// a transmitting port over a channel flat across 90 kHz gives close to 1.
pub const CRS_COHERENCE_THRESHOLD: f32 = 0.5;

/// Findings from the CRS.
#[derive(Debug, Clone, PartialEq)]
pub struct CrsReport {
    /// Coherence of ports 0..=3 over the detected bandwidth (the central 6 RB if none).
    pub port_coherence: [f32; 4],
    /// 1, 2 or 4 (0 if port 0 itself is not coherent).
    pub n_ports: usize,
    /// Widest bandwidth (resource blocks) whose edge carries CRS, if any.
    pub n_rb: Option<usize>,
    /// Coherence of port 0 on the outer band of each candidate bandwidth, widest first.
    pub edge_coherence: Vec<(usize, f32)>,
}

fn demod_symbols(
    samples: &[Complex32],
    frame_start: i64,
    ofdm: &Ofdm,
) -> Result<Vec<GridSymbol>, LteError> {
    let n_symb = ofdm.cyclic_prefix().symbols_per_slot();
    let backoff = (ofdm.cp_len(1) / 4) as i64;
    let mut out = Vec::new();
    for slot in 0..20 {
        for l in [0, 1, n_symb - 3] {
            let start = frame_start
                + (slot * ofdm.slot_len() + ofdm.useful_offset_in_slot(l)) as i64
                - backoff;
            if start < 0 || start as usize + ofdm.fft_size() > samples.len() {
                continue;
            }
            let s = start as usize;
            out.push(GridSymbol {
                index: SymbolIndex { slot, l },
                values: ofdm.demodulate_symbol(&samples[s..s + ofdm.fft_size()])?,
            });
        }
    }
    Ok(out)
}

/// Port-0 pilot coherence restricted to subcarriers `k < edge` or `k >= n_sc - edge`.
fn edge_coherence(
    symbols: &[GridSymbol],
    cell_id: u16,
    n_rb: usize,
    edge: usize,
    cp: CyclicPrefix,
) -> Result<f32, LteError> {
    let n_sc = 12 * n_rb;
    let (mut cross, mut power) = (Complex32::new(0.0, 0.0), 0.0f32);
    for s in symbols {
        let el = crs_elements(0, s.index.slot, s.index.l, cell_id, n_rb, cp)?;
        let est: Vec<(usize, Complex32)> = el
            .iter()
            .filter(|e| e.k < edge || e.k >= n_sc - edge)
            .map(|e| (e.k, s.values[e.k] * e.value.conj()))
            .collect();
        for w in est.windows(2) {
            if w[1].0 - w[0].0 == 6 {
                cross += w[0].1 * w[1].1.conj();
                power += 0.5 * (w[0].1.norm_sqr() + w[1].1.norm_sqr());
            }
        }
    }
    Ok(if power > 0.0 {
        cross.norm() / power
    } else {
        0.0
    })
}

/// Port count and bandwidth from the CRS of every complete symbol of the frame starting at
/// `frame_start` (input at `fft_size * 15 kHz`, CFO removed).
pub fn detect_from_crs(
    samples: &[Complex32],
    frame_start: i64,
    fft_size: usize,
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<CrsReport, LteError> {
    let narrow = Ofdm::new(fft_size, 6, cp)?;
    let symbols = demod_symbols(samples, frame_start, &narrow)?;
    if symbols.is_empty() {
        return Err(LteError::NotEnoughSamples {
            stage: "CRS detection",
            needed: fft_size * 2,
            got: samples.len(),
        });
    }
    let port0 = estimate_channels(&symbols, cell_id, 6, cp, 1)?;
    let port0_present = port0
        .first()
        .is_some_and(|c| c.coherence > CRS_COHERENCE_THRESHOLD);
    let candidates: Vec<usize> = Bandwidth::ALL
        .iter()
        .map(|b| b.n_rb())
        .filter(|&n| 12 * n < fft_size)
        .collect();
    let mut edge = Vec::new();
    let mut n_rb = None;
    for i in (1..candidates.len()).rev() {
        let (wide, smaller) = (candidates[i], candidates[i - 1]);
        let ofdm = Ofdm::new(fft_size, wide, cp)?;
        let syms = demod_symbols(samples, frame_start, &ofdm)?;
        let c = edge_coherence(&syms, cell_id, wide, 6 * (wide - smaller), cp)?;
        edge.push((wide, c));
        if c > CRS_COHERENCE_THRESHOLD {
            n_rb = Some(wide);
            break;
        }
    }
    if n_rb.is_none() && port0_present {
        n_rb = candidates.first().copied();
    }
    // Port coherence over the whole detected band (more pilot pairs, a lower noise floor).
    let grid_rb = n_rb.unwrap_or(6);
    let syms = demod_symbols(samples, frame_start, &Ofdm::new(fft_size, grid_rb, cp)?)?;
    let ch = estimate_channels(&syms, cell_id, grid_rb, cp, 4)?;
    let mut port_coherence = [0.0f32; 4];
    for (c, p) in port_coherence.iter_mut().zip(&ch) {
        *c = p.coherence;
    }
    let present = |p: usize| port_coherence[p] > CRS_COHERENCE_THRESHOLD;
    let n_ports = if !present(0) {
        0
    } else if present(2) && present(3) {
        4
    } else if present(1) {
        2
    } else {
        1
    };
    Ok(CrsReport {
        port_coherence,
        n_ports,
        n_rb,
        edge_coherence: edge,
    })
}

/// Evidence that a cell found by its sync signals is there: the coherence of its port-0 CRS
/// over the downlink subframes of a stretch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrsPresence {
    /// `|sum H_k H_{k+1}*| / sum (|H_k|^2 + |H_{k+1}|^2) / 2` over neighbouring pilots (6
    /// subcarriers apart) of every port-0 CRS symbol used.
    pub coherence: f64,
    /// Pilot pairs summed.
    pub pairs: usize,
    /// Pilot pairs of one frame: the independent terms of the sum when a signal repeats
    /// every frame (see `threshold`).
    pub pairs_per_frame: usize,
    /// Threshold for the false-alarm probability asked. Noise on the pilots gives a
    /// normalised sum about complex Gaussian with `E|m|^2 = 1 / pairs`; but what repeats every
    /// 10 ms (other cells' CRS, PSS, SSS, whose sequences are the same in the same slot of
    /// every frame, like ours) adds up over the frames as coherently as our own pilots, so
    /// the sum has only `pairs_per_frame` independent terms: `P(m > t) = exp(-n t^2)` with
    /// `n = pairs_per_frame` (a phantom of the shared captures reached 0.1 where the
    /// `pairs` bound allowed 0.063).
    pub threshold: f64,
}

impl CrsPresence {
    /// Whether the CRS confirm the cell.
    pub fn confirmed(&self) -> bool {
        self.pairs > 0 && self.coherence > self.threshold
    }
}

/// The slots and symbols with port-0 CRS that are downlink in every configuration: all of
/// them in FDD; in TDD subframes 0 and 5 and the first symbol of the DwPTS of subframes 1 and
/// 6 (TS 36.211 Tables 4.2-1, 4.2-2: the DwPTS has at least 3 symbols).
fn downlink_crs_symbols(duplex: DuplexMode, cp: CyclicPrefix) -> Vec<SymbolIndex> {
    let n_symb = cp.symbols_per_slot();
    let mut out = Vec::new();
    for slot in 0..20 {
        let ls: &[usize] = match duplex {
            DuplexMode::Fdd => &[0, n_symb - 3],
            DuplexMode::Tdd => match slot {
                0 | 1 | 10 | 11 => &[0, n_symb - 3],
                2 | 12 => &[0],
                _ => &[],
            },
        };
        out.extend(ls.iter().map(|&l| SymbolIndex { slot, l }));
    }
    out
}

/// [`CrsPresence`] of `cell_id` in `samples` (at `fft_size * 15 kHz`, carrier offset already
/// removed) from the frame starting at `frame_start` on, frames `10 ms (1 + drift)` apart
/// (the receiver's sampling-rate error, see [`crate::scan::sampling_offset`]). Only the
/// always-downlink CRS symbols of the duplex mode are read, on the central 6 RB (the same
/// pilots for every bandwidth, §6.10.1.2).
#[allow(clippy::too_many_arguments)]
pub fn crs_presence(
    samples: &[Complex32],
    frame_start: i64,
    drift: f64,
    fft_size: usize,
    cell_id: u16,
    duplex: DuplexMode,
    cp: CyclicPrefix,
    p_false_alarm: f64,
) -> Result<CrsPresence, LteError> {
    CrsSymbols::new(samples, frame_start, drift, &[], fft_size, duplex, cp)?.presence(
        cell_id,
        0,
        p_false_alarm,
    )
}

/// The port-0 CRS of one cell on the central 6 RB in the two CRS symbols (`l = 0`,
/// `N_symb - 3`) of every slot of a frame.
#[derive(Debug, Clone)]
pub struct CrsPilots {
    cp: CyclicPrefix,
    late: usize,
    /// Per slot: the elements of symbol 0, then of symbol `N_symb - 3`.
    by_slot: Vec<[Vec<crate::crs::CrsElement>; 2]>,
}

impl CrsPilots {
    /// The pilots of `cell_id` with cyclic prefix `cp`.
    pub fn new(cell_id: u16, cp: CyclicPrefix) -> Result<Self, LteError> {
        let late = cp.symbols_per_slot() - 3;
        let mut by_slot = Vec::with_capacity(20);
        for slot in 0..20 {
            by_slot.push([
                crs_elements(0, slot, 0, cell_id, 6, cp)?,
                crs_elements(0, slot, late, cell_id, 6, cp)?,
            ]);
        }
        Ok(Self { cp, late, by_slot })
    }

    /// The elements of symbol `l` of `slot` (none for a symbol without port-0 CRS).
    pub(crate) fn at(&self, slot: usize, l: usize) -> &[crate::crs::CrsElement] {
        match l {
            0 => &self.by_slot[slot][0],
            l if l == self.late => &self.by_slot[slot][1],
            _ => &[],
        }
    }
}

/// The always-downlink CRS symbols of a stretch, demodulated once so that many cell
/// identities (and both half-frame timings) can be tested on them: the CRS is a test of the
/// identity in its own right, with far more pilots than the 62 SSS subcarriers.
#[derive(Debug, Clone)]
pub struct CrsSymbols {
    /// (slot within its frame, symbol, subcarriers of the central 6 RB) per symbol read.
    grids: Vec<(usize, usize, Vec<Complex32>)>,
    /// Symbols read in the fullest frame.
    per_frame: usize,
    cp: CyclicPrefix,
}

impl CrsSymbols {
    /// Demodulates the symbols that [`crs_presence`] reads; `steps` (stream sample from
    /// which it holds, samples added) re-time the stretch across discontinuities of the
    /// recording (empty for a continuous one).
    pub fn new(
        samples: &[Complex32],
        frame_start: i64,
        drift: f64,
        steps: &[(f64, f64)],
        fft_size: usize,
        duplex: DuplexMode,
        cp: CyclicPrefix,
    ) -> Result<Self, LteError> {
        let ofdm = Ofdm::new(fft_size, 6, cp)?;
        // Half the prefix: a frame start a few samples late (a same-root neighbour or the
        // first path of a long channel pulling the PSS peak) or a drift slightly off keeps
        // every window inside the prefix over the stretch, where a late window takes in the
        // next symbol.
        let backoff = (ofdm.cp_len(1) / 2) as i64;
        let frame = (20 * ofdm.slot_len()) as f64 * (1.0 + drift);
        let symbols = downlink_crs_symbols(duplex, cp);
        let mut grids = Vec::new();
        let mut per_frame = 0usize;
        let frames = (samples.len() as f64 / frame).ceil() as i64 + 1;
        for m in -1..frames {
            let f0 = frame_start as f64 + m as f64 * frame;
            let mut this_frame = 0usize;
            for s in &symbols {
                let nominal =
                    f0 + (s.slot * ofdm.slot_len() + ofdm.useful_offset_in_slot(s.l)) as f64;
                let shift = steps
                    .iter()
                    .take_while(|(at, _)| *at <= nominal)
                    .last()
                    .map_or(0.0, |s| s.1);
                let start = (nominal + shift).round() as i64 - backoff;
                if start < 0 || start as usize + fft_size > samples.len() {
                    continue;
                }
                let st = start as usize;
                let y = ofdm.demodulate_symbol(&samples[st..st + fft_size])?;
                grids.push((s.slot, s.l, y));
                this_frame += 1;
            }
            per_frame = per_frame.max(this_frame);
        }
        Ok(Self {
            grids,
            per_frame,
            cp,
        })
    }

    /// [`CrsPresence`] of `cell_id` with the frame taken to start `slot_shift` slots after
    /// the one the symbols were read from (10: the other half-frame timing).
    pub fn presence(
        &self,
        cell_id: u16,
        slot_shift: usize,
        p_false_alarm: f64,
    ) -> Result<CrsPresence, LteError> {
        self.presence_of(
            &CrsPilots::new(cell_id, self.cp)?,
            slot_shift,
            p_false_alarm,
        )
    }

    /// [`Self::presence`] with the cell's pilots computed already (one [`CrsPilots`] serves
    /// every stretch and timing tried for the same identity and CP).
    pub fn presence_of(
        &self,
        pilots: &CrsPilots,
        slot_shift: usize,
        p_false_alarm: f64,
    ) -> Result<CrsPresence, LteError> {
        if pilots.cp != self.cp {
            return Err(crate::error::invalid(
                "pilots",
                format!("{:?}", pilots.cp),
                "the CP the symbols were read with",
            ));
        }
        let (mut cross, mut power, mut pairs) = (Complex32::new(0.0, 0.0), 0.0f64, 0usize);
        for (slot, l, y) in &self.grids {
            let slot = (slot + slot_shift) % 20;
            let el = pilots.at(slot, *l);
            let mut prev: Option<Complex32> = None;
            for e in el {
                let h = y[e.k] * e.value.conj();
                if let Some(q) = prev {
                    cross += q * h.conj();
                    power += 0.5 * (q.norm_sqr() + h.norm_sqr()) as f64;
                    pairs += 1;
                }
                prev = Some(h);
            }
        }
        let pairs_per_frame = if self.grids.is_empty() {
            0
        } else {
            self.per_frame * (pairs / self.grids.len())
        };
        let coherence = if power > 0.0 {
            cross.norm() as f64 / power
        } else {
            0.0
        };
        let threshold = if pairs_per_frame > 0 {
            ((1.0 / p_false_alarm.clamp(1e-300, 1.0)).ln() / pairs_per_frame as f64).sqrt()
        } else {
            f64::INFINITY
        };
        Ok(CrsPresence {
            coherence,
            pairs,
            pairs_per_frame,
            threshold,
        })
    }
}
