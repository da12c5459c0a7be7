//! One eNodeB's downlink waveform at an arbitrary, slowly varying delay, OFDM symbol by OFDM
//! symbol (TS 36.211 §6.12).
//!
//! Frames come from [`cellnav_lte::transmitter::build_frame`] (PSS, SSS, CRS of every port,
//! PBCH with its MIB and SFN, QPSK filler), the ports summed with unit gains (one channel for
//! every antenna), the grid cut to the central resource blocks the output FFT holds
//! (`12 N_RB < N`, an ideal anti-alias filter). A cell wider than the output is built on the
//! narrowest standard grid that covers the output (its central CRS are the wide grid's: the
//! CRS index `m' = m + N_RB^max - N_RB` of TS 36.211 §6.10.1.2 fixes them by absolute
//! frequency; PSS, SSS and PBCH sit in the central 6 RB), and its PBCH is then re-encoded from
//! the cell's true MIB (TS 36.212 §5.3.1, TS 36.211 §6.6) over the narrow grid's: building the
//! full 20 MHz grid per frame costs ten times more than the rest of the synthesis. A symbol whose transmit sample index is `S`
//! reaches the receiver when `n + off = S`, `off = f_s (t0 - rho(t) / c)`; with `off`
//! evaluated once per symbol (it changes by less than 1e-5 samples within one), the useful
//! part at receive sample `n` is `x(P + phi) = sum_k X_k e^{j 2 pi k (P + phi) / N}`,
//! `P = n + floor(off) - U` (integer, `U` the useful start) and `phi = frac(off)`: the IFFT of
//! `X_k e^{j 2 pi k phi / N}` read cyclically, i.e. an exact band-limited fractional delay of
//! each symbol. A symbol covers the receive samples from its own start to the next symbol's,
//! so symbols tile the stream whichever way the delay drifts.

use cellnav_lte::LteError;
use cellnav_lte::frame::DuplexMode;
use cellnav_lte::mib::{Mib, PhichDuration, PhichResource};
use cellnav_lte::ofdm::{Bandwidth, CyclicPrefix, Ofdm};
use cellnav_lte::pbch::{bch_encode, pbch_bits_per_frame, qpsk};
use cellnav_lte::pbch_mapping::{pbch_grid_subcarrier, pbch_resource_elements};
use cellnav_lte::si_broadcast::{SiBroadcast, add_system_information};
use cellnav_lte::transmit_diversity::precode;
use cellnav_lte::transmitter::{CellConfig, FrameGrid, build_frame};
use num_complex::{Complex32, Complex64};

/// Frames of grids kept (a block may straddle a frame boundary).
const CACHED_FRAMES: usize = 2;

/// One cell's waveform generator at one output FFT size.
#[derive(Debug, Clone)]
pub(crate) struct CellWaveform {
    cfg: CellConfig,
    bandwidth: Bandwidth,
    /// Bandwidth of the grid actually built (`bandwidth` or a narrower one).
    grid_bandwidth: Bandwidth,
    ofdm: Ofdm,
    n_rb_out: usize,
    /// Signed subcarrier index (`f / 15 kHz`) of output grid element `k`.
    first_index: i64,
    frame_len: i64,
    slot_len: i64,
    n_symb: usize,
    scale: f32,
    cache: Vec<(i64, Vec<Vec<Complex32>>)>,
    /// SIB1 / SIB4 broadcast (`cellnav_lte::si_broadcast`), when configured.
    si: Option<SiBroadcast>,
}

impl CellWaveform {
    /// `pci` with `ports` CRS ports, `bandwidth`, sampled with an FFT of `fft_size` (a
    /// multiple of 128).
    pub(crate) fn new(
        pci: u16,
        ports: usize,
        bandwidth: Bandwidth,
        fft_size: usize,
    ) -> Result<Self, LteError> {
        let n_rb_out = bandwidth.n_rb().min((fft_size.saturating_sub(1)) / 12);
        let ofdm = Ofdm::new(fft_size, n_rb_out, CyclicPrefix::Normal)?;
        let grid_bandwidth = Bandwidth::ALL
            .into_iter()
            .find(|b| b.n_rb() >= n_rb_out)
            .filter(|b| b.n_rb() < bandwidth.n_rb())
            .unwrap_or(bandwidth);
        let cfg = CellConfig {
            cell_id: pci,
            cp: CyclicPrefix::Normal,
            duplex: DuplexMode::Fdd,
            n_ports: ports,
            mib: Mib::new(bandwidth, PhichDuration::Normal, PhichResource::One, 0)?,
        };
        // Validates the identity and the port count once.
        build_frame(&cfg, 0)?;
        Ok(Self {
            slot_len: ofdm.slot_len() as i64,
            frame_len: 20 * ofdm.slot_len() as i64,
            n_symb: CyclicPrefix::Normal.symbols_per_slot(),
            first_index: -(6 * n_rb_out as i64),
            scale: (fft_size as f32).sqrt(),
            cfg,
            bandwidth,
            grid_bandwidth,
            ofdm,
            n_rb_out,
            cache: Vec::new(),
            si: None,
        })
    }

    /// The same cell broadcasting `si` (SIB1, SIB4). The PDCCH spans the whole band, so the
    /// output must hold every resource block of the cell (no narrowed grid).
    pub(crate) fn with_system_information(mut self, si: SiBroadcast) -> Result<Self, LteError> {
        if self.n_rb_out < self.bandwidth.n_rb() {
            return Err(LteError::InvalidParameter {
                field: "sample_rate_hz",
                value: format!("{} RB of {}", self.n_rb_out, self.bandwidth.n_rb()),
                reason: "a rate whose FFT holds the whole cell for system information",
            });
        }
        let mut grid = build_frame(&self.cfg, 0)?;
        add_system_information(&mut grid, &self.cfg, &si, 0)?;
        self.si = Some(si);
        Ok(self)
    }

    /// Samples per frame.
    #[allow(dead_code)]
    pub(crate) fn frame_len(&self) -> i64 {
        self.frame_len
    }

    /// The per-port grids of SFN `sfn` on the grid bandwidth, with the true MIB's PBCH.
    pub(crate) fn build(&self, sfn: u16) -> Result<FrameGrid, LteError> {
        let (d, r) = (PhichDuration::Normal, PhichResource::One);
        let mut cfg = self.cfg.clone();
        cfg.mib = Mib::new(self.grid_bandwidth, d, r, sfn)?;
        let mut grid = build_frame(&cfg, sfn)?;
        if let Some(si) = &self.si {
            add_system_information(&mut grid, &cfg, si, sfn)?;
        }
        if self.grid_bandwidth != self.bandwidth {
            let mib = Mib::new(self.bandwidth, d, r, sfn)?;
            let cp = cfg.cp;
            let bits = bch_encode(&mib.to_bits(), cfg.n_ports, cfg.cell_id, cp)?;
            let q = pbch_bits_per_frame(cp);
            let part = usize::from(sfn % 4) * q;
            let y = precode(&qpsk(&bits[part..part + q]), cfg.n_ports)?;
            let n_rb = self.grid_bandwidth.n_rb();
            for (i, re) in pbch_resource_elements(cfg.cell_id, cp)
                .into_iter()
                .enumerate()
            {
                let k = pbch_grid_subcarrier(re, n_rb)?;
                for (port, g) in grid.iter_mut().enumerate() {
                    g[self.n_symb + re.l][k] = y[port][i];
                }
            }
        }
        Ok(grid)
    }

    fn frame_grid(&mut self, frame: i64) -> Result<usize, LteError> {
        if let Some(i) = self.cache.iter().position(|(f, _)| *f == frame) {
            return Ok(i);
        }
        let grid = self.build(frame.rem_euclid(1024) as u16)?;
        let cut = 6 * (self.grid_bandwidth.n_rb() - self.n_rb_out);
        let width = 12 * self.n_rb_out;
        let symbols = grid.first().map_or(0, Vec::len);
        let combined: Vec<Vec<Complex32>> = (0..symbols)
            .map(|s| {
                (0..width)
                    .map(|k| grid.iter().map(|p| p[s][cut + k]).sum::<Complex32>() * self.scale)
                    .collect()
            })
            .collect();
        if self.cache.len() >= CACHED_FRAMES {
            self.cache.remove(0);
        }
        self.cache.push((frame, combined));
        Ok(self.cache.len() - 1)
    }

    fn symbol_start(&self, frame: i64, slot: usize, l: usize) -> i64 {
        frame * self.frame_len
            + slot as i64 * self.slot_len
            + self.ofdm.symbol_offset_in_slot(l) as i64
    }

    /// The symbol `(frame, slot, l)` holding transmit sample `m`.
    fn locate(&self, m: i64) -> (i64, usize, usize) {
        let frame = m.div_euclid(self.frame_len);
        let q = m - frame * self.frame_len;
        let slot = (q / self.slot_len) as usize;
        let in_slot = (q - slot as i64 * self.slot_len) as usize;
        let l = (0..self.n_symb)
            .rev()
            .find(|&l| self.ofdm.symbol_offset_in_slot(l) <= in_slot)
            .unwrap_or(0);
        (frame, slot.min(19), l)
    }

    fn next_symbol(&self, (f, slot, l): (i64, usize, usize)) -> (i64, usize, usize) {
        if l + 1 < self.n_symb {
            (f, slot, l + 1)
        } else if slot + 1 < 20 {
            (f, slot + 1, 0)
        } else {
            (f + 1, 0, 0)
        }
    }

    fn prev_symbol(&self, (f, slot, l): (i64, usize, usize)) -> (i64, usize, usize) {
        if l > 0 {
            (f, slot, l - 1)
        } else if slot > 0 {
            (f, slot - 1, self.n_symb - 1)
        } else {
            (f - 1, 19, self.n_symb - 1)
        }
    }

    /// Writes receive samples `a .. a + out.len()` (unit resource elements scaled by
    /// `sqrt(N)`), `off(n)` giving the transmit-minus-receive offset at receive sample `n`.
    pub(crate) fn render(
        &mut self,
        a: i64,
        off: &mut dyn FnMut(f64) -> f64,
        out: &mut [Complex32],
    ) -> Result<(), LteError> {
        let b = a + out.len() as i64;
        let n = self.ofdm.fft_size() as i64;
        let off_a = off(a as f64);
        let mut cur = self.prev_symbol(self.locate((a as f64 + off_a).floor() as i64));
        let start = |s: &Self, c: (i64, usize, usize)| s.symbol_start(c.0, c.1, c.2);
        let mut s_cur = start(self, cur);
        let mut off_cur = off(s_cur as f64 - off_a);
        let mut r_cur = (s_cur as f64 - off_cur).ceil() as i64;
        let mut ramped = vec![Complex32::new(0.0, 0.0); 12 * self.n_rb_out];
        loop {
            let next = self.next_symbol(cur);
            let s_next = start(self, next);
            let off_next = off(s_next as f64 - off_a);
            let r_next = (s_next as f64 - off_next).ceil() as i64;
            let (lo, hi) = (r_cur.max(a), r_next.min(b));
            if lo < hi {
                let (f, slot, l) = cur;
                let gi = self.frame_grid(f)?;
                let phi = off_cur - off_cur.floor();
                let base = Complex64::from_polar(1.0, std::f64::consts::TAU * phi / n as f64);
                let mut z = Complex64::from_polar(
                    1.0,
                    std::f64::consts::TAU * phi * self.first_index as f64 / n as f64,
                );
                let half = 6 * self.n_rb_out;
                let row = &self.cache[gi].1[slot * self.n_symb + l];
                for (k, (x, o)) in row.iter().zip(ramped.iter_mut()).enumerate() {
                    if k == half {
                        z *= base; // DC is not in the grid
                    }
                    *o = x * Complex32::new(z.re as f32, z.im as f32);
                    z *= base;
                }
                let sym = self.ofdm.modulate_symbol(l, &ramped)?;
                let cp = self.ofdm.cp_len(l) as i64;
                let useful = s_cur + cp;
                let shift = off_cur.floor() as i64;
                for rx in lo..hi {
                    let p = rx + shift - useful;
                    let idx = if (-cp..n).contains(&p) {
                        cp + p
                    } else {
                        cp + p.rem_euclid(n)
                    };
                    out[(rx - a) as usize] = sym[idx as usize];
                }
            }
            if r_next >= b {
                return Ok(());
            }
            cur = next;
            s_cur = s_next;
            off_cur = off_next;
            r_cur = r_next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cellnav_lte::crs::is_crs_re;

    #[allow(clippy::needless_range_loop)] // k indexes both grids at different offsets
    /// The narrow build of a 20 MHz cell equals the full build on every CRS element and on
    /// the central 6 RB of the PBCH symbols, for every port.
    #[test]
    fn narrow_build_matches_the_wide_grid_centre() {
        for (pci, sfn) in [(216, 0u16), (489, 5), (216, 514), (489, 1023)] {
            let w = CellWaveform::new(pci, 2, Bandwidth::Mhz20, 128).expect("cell");
            assert_eq!(w.grid_bandwidth, Bandwidth::Mhz3);
            let narrow = w.build(sfn).expect("narrow");
            let mut cfg = w.cfg.clone();
            cfg.mib = Mib::new(
                Bandwidth::Mhz20,
                PhichDuration::Normal,
                PhichResource::One,
                sfn,
            )
            .expect("mib");
            let wide = build_frame(&cfg, sfn).expect("wide");
            let (nn, nw) = (15usize, 100usize);
            let mut compared = 0;
            for port in 0..2 {
                for sym in 0..140 {
                    let (slot, l) = (sym / 7, sym % 7);
                    for k in 0..12 * nn {
                        let kw = k + 6 * (nw - nn);
                        let central = (6 * nn - 36..6 * nn + 36).contains(&k);
                        let pbch = slot == 1 && l < 4 && central;
                        if pbch || is_crs_re(k, l, slot, pci, 2, CyclicPrefix::Normal) {
                            assert_eq!(
                                narrow[port][sym][k], wide[port][sym][kw],
                                "{sfn} {port} {sym} {k}"
                            );
                            compared += 1;
                        }
                    }
                }
            }
            assert!(compared > 3000, "{compared}");
        }
    }

    /// A cell with system information carries a decodable SIB1 in subframe 5 of even frames
    /// and the SIB4 message in subframe 0 of frames 0, 8, ...; a narrowed cell refuses it.
    #[test]
    fn system_information_is_in_the_frames() {
        use cellnav_lte::control::decode::decode_system_information;
        use cellnav_lte::control::{ControlConfig, FrameStructure};
        let si = SiBroadcast::new([0, 0, 1], &[0, 1], 1, 77, &[8, 9]);
        let w = CellWaveform::new(7, 2, Bandwidth::Mhz1_4, 128)
            .expect("cell")
            .with_system_information(si)
            .expect("SI");
        let cfg = ControlConfig {
            cell_id: 7,
            n_rb: 6,
            n_ports: 2,
            cp: CyclicPrefix::Normal,
            phich_duration: PhichDuration::Normal,
            phich_resource: PhichResource::One,
            frame: FrameStructure::Fdd,
        };
        for (sfn, sf, present) in [
            (0u16, 5usize, true),
            (0, 0, true),
            (1, 5, false),
            (8, 0, true),
        ] {
            let g = w.build(sfn).expect("frame");
            // Port 0 and port 1 through unit gains, as the waveform sums them.
            let grid: Vec<Vec<Complex32>> = (14 * sf..14 * sf + 14)
                .map(|s| g[0][s].iter().zip(&g[1][s]).map(|(a, b)| a + b).collect())
                .collect();
            let ok = decode_system_information(&grid, &cfg, sf).is_ok_and(|d| d.crc_ok);
            assert_eq!(ok, present, "SFN {sfn} subframe {sf}");
        }
        let wide = CellWaveform::new(7, 2, Bandwidth::Mhz20, 128).expect("cell");
        let si = SiBroadcast::new([0, 0, 1], &[0, 1], 1, 77, &[8]);
        assert!(wide.with_system_information(si).is_err());
    }
}
