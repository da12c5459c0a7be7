//! The control and shared channel receiver on the srsRAN recordings (see
//! `/work/shared/data/lte/srsran/SOURCE.md` for origin and known answers). Skips with a message
//! when the data folder is absent.

mod common;

use common::read_cf32;

use cellnav_lte::cell_search::{CellSearchConfig, decode_mib, search_cell};
use cellnav_lte::cfo::mix;
use cellnav_lte::control::dci::Dci;
use cellnav_lte::control::decode::{
    decode_si_control, decode_system_information, demodulate_first_slot, demodulate_subframe,
};
use cellnav_lte::control::equalizer::estimate_subframe_channel;
use cellnav_lte::control::pcfich::decode_pcfich;
use cellnav_lte::control::{ControlConfig, FrameStructure};
use cellnav_lte::mib::{PhichDuration, PhichResource};
use cellnav_lte::ofdm::CyclicPrefix;
use num_complex::Complex32;

/// SOURCE.md says CFI = 2 for this file, but the srsRAN test that ships it
/// (`lib/src/phy/phch/test/pcfich_file_test.c`) passes only when the decoded CFI is 1 (with
/// its correlation distance above 2.8), and the soft bits here match the CFI 1 code word of
/// TS 36.212 Table 5.3.4-1 exactly (normalised correlation 1.0). The test asserts 1 and that
/// the other two code words are far off.
#[test]
fn signal_10m_pcfich_gives_cfi_1_as_srsran_tests_it() {
    let Some(x) = read_cf32("signal.10M.dat") else {
        return;
    };
    let cell = search_cell(&x, 1024, &CellSearchConfig::default()).expect("cell found");
    let y = mix(&x, -cell.cfo_hz, 15.36e6);
    // SOURCE.md: PCI 150, 2 ports, 50 PRB; the file holds slot 0 of subframe 0. The MIB (in
    // slot 1) is not in the file: its PHICH fields do not enter the PCFICH.
    let cfg = ControlConfig {
        cell_id: cell.cell_id,
        n_rb: 50,
        n_ports: 2,
        cp: cell.cp,
        phich_duration: PhichDuration::Normal,
        phich_resource: PhichResource::One,
        frame: FrameStructure::Fdd,
    };
    let grid = demodulate_first_slot(&y, cell.frame_start, 1024, 50, cell.cp, 0).unwrap();
    let ch = estimate_subframe_channel(&grid, &cfg, 0).unwrap();
    let d = decode_pcfich(&grid, &ch, &cfg, 0).unwrap();
    eprintln!("{d:?}, noise variance {:.3e}", ch.noise_var);
    assert_eq!(d.cfi, 1);
    assert!(d.correlation > 0.9 && d.margin > 0.5, "{d:?}");
    // Decoded as the wrong cell the scrambling does not match.
    let wrong = ControlConfig {
        cell_id: 151,
        ..cfg
    };
    let w = decode_pcfich(&grid, &ch, &wrong, 0).unwrap();
    assert!(w.correlation < d.correlation - 0.3, "{w:?}");
}

#[test]
fn amarisoft_si_rnti_dci_1a() {
    let Some(x) = read_cf32("signal.1.92M.amar.dat") else {
        return;
    };
    let cell = search_cell(&x, 128, &CellSearchConfig::default()).expect("cell found");
    let mib = decode_mib(&x, 128, &cell).expect("MIB decodes");
    eprintln!("{cell:?}\n{mib:?}");
    let y = mix(&x, -cell.cfo_hz, 1.92e6);
    let cfg = ControlConfig {
        cell_id: cell.cell_id,
        n_rb: mib.mib.bandwidth.n_rb(),
        n_ports: mib.n_ports,
        cp: CyclicPrefix::Normal,
        phich_duration: mib.mib.phich_duration,
        phich_resource: mib.mib.phich_resource,
        frame: FrameStructure::Fdd,
    };
    let mut found = Vec::new();
    for sf in 0..10 {
        let grid = demodulate_subframe(&y, cell.frame_start, 128, cfg.n_rb, cfg.cp, sf).unwrap();
        match decode_si_control(&grid, &cfg, sf) {
            Ok((ctl, _)) => {
                eprintln!("subframe {sf}: {ctl:?}");
                found.push((sf, ctl));
            }
            Err(e) => eprintln!("subframe {sf}: {e}"),
        }
    }
    // SIB1 is sent in subframe 5 of even frames (TS 36.331 §5.2.1.2; the MIB gives SFN 656);
    // a second SI-RNTI DCI (another SI message, in its SI window) is in subframe 2.
    let sfs: Vec<usize> = found.iter().map(|f| f.0).collect();
    assert_eq!(sfs, [2, 5]);
    assert!(
        found
            .iter()
            .all(|(_, c)| c.pcfich.cfi == 3 && c.pcfich.correlation > 0.9)
    );
    let ctl = &found[1].1;
    let Dci::Format1A(d) = ctl.dci.dci else {
        panic!("expected format 1A, got {:?}", ctl.dci.dci);
    };
    // SOURCE.md: localized, RIV 11, MCS 2, RV 0, HARQ process 0.
    assert!(!d.distributed);
    assert_eq!((d.riv, d.mcs, d.rv, d.harq), (11, 2, 0, 0));
    // The PDSCH it schedules: all 6 PRBs, QPSK, TBS from I_TBS = 2 and N_PRB^1A.
    let grid = demodulate_subframe(&y, cell.frame_start, 128, cfg.n_rb, cfg.cp, 5).unwrap();
    let si = decode_system_information(&grid, &cfg, 5).unwrap();
    let hex: String = si.tb_bytes.iter().map(|b| format!("{b:02x}")).collect();
    eprintln!(
        "SIB1 PDSCH: {:?}, TBS {} bits, CRC ok {}: {hex}",
        si.allocation, si.tbs_bits, si.crc_ok
    );
    assert!(si.crc_ok, "CRC-24A of the SI-RNTI PDSCH");
    // TPC = 01: its LSB selects N_PRB^1A = 3 (TS 36.212 §5.3.3.1.3), TBS(I_TBS 2, 3 PRB) = 144
    // bits; N_PRB^1A = 2 (72 bits) would fail the CRC.
    assert_eq!((d.tpc, si.tbs_bits), (1, 144));
    let msg = cellnav_rrc::decode_bcch_dl_sch(&si.tb_bytes).expect("SIB1 decodes");
    eprintln!("{msg:#?}");
    assert!(
        matches!(msg, cellnav_rrc::BcchDlSchMessage::Sib1(_)),
        "{msg:?}"
    );
    assert_eq!((si.allocation.start, si.allocation.length), (0, 6));
    // The other SI message of subframe 2 decodes too.
    let grid = demodulate_subframe(&y, cell.frame_start, 128, cfg.n_rb, cfg.cp, 2).unwrap();
    let si2 = decode_system_information(&grid, &cfg, 2).unwrap();
    let hex2: String = si2.tb_bytes.iter().map(|b| format!("{b:02x}")).collect();
    eprintln!(
        "subframe 2 SI PDSCH: {:?}, TBS {}, CRC ok {}: {hex2}",
        si2.dci.dci, si2.tbs_bits, si2.crc_ok
    );
    assert!(si2.crc_ok, "CRC-24A of the subframe 2 SI message (RV 3)");
    let msg2 = cellnav_rrc::decode_bcch_dl_sch(&si2.tb_bytes).expect("SI message decodes");
    eprintln!("{msg2:?}");
    assert!(
        matches!(msg2, cellnav_rrc::BcchDlSchMessage::SystemInformation(_)),
        "{msg2:?}"
    );
}

/// The 2-port PDCCH of signal.10M.dat (CFI 1, 8 CCEs) holds no SI-RNTI DCI, but an
/// RNTI-agnostic search finds a DCI of 27 bits, the format 0/1A size of 50 PRB: decoding the
/// candidate with RNTI 0 leaves `CRC xor RNTI` in the parity bits, and re-encoding the payload
/// with that RNTI reproduces every one of the 144 hard bits of CCEs 0-1 (aggregation 2), which
/// a wrong REG layout, interleaver, shift or scrambling could not do (some 43-bit code word
/// matching 129 independent received bits by chance has probability below 2^-86). The RNTI
/// found, 0x504a, is a C-RNTI and the flag bit says format 0 (an uplink grant).
#[test]
fn signal_10m_two_port_pdcch_carries_a_format_0_grant() {
    use cellnav_lte::control::dci::{DciFormat, dci_bits, dci_decode, dci_encode};
    use cellnav_lte::control::pdcch::{PdcchLayout, pdcch_soft_bits};
    let Some(x) = read_cf32("signal.10M.dat") else {
        return;
    };
    let cell = search_cell(&x, 1024, &CellSearchConfig::default()).expect("cell found");
    let y = mix(&x, -cell.cfo_hz, 15.36e6);
    // PCI 150's MIB (signal.1.92M.dat, same cell): PHICH normal, N_g = 1.
    let cfg = ControlConfig {
        cell_id: 150,
        n_rb: 50,
        n_ports: 2,
        cp: cell.cp,
        phich_duration: PhichDuration::Normal,
        phich_resource: PhichResource::One,
        frame: FrameStructure::Fdd,
    };
    let grid = demodulate_first_slot(&y, cell.frame_start, 1024, 50, cell.cp, 0).unwrap();
    let ch = estimate_subframe_channel(&grid, &cfg, 0).unwrap();
    let layout = PdcchLayout::new(&cfg, 1, 0).unwrap();
    assert_eq!(layout.n_cce, 8);
    let soft = pdcch_soft_bits(&grid, &ch, &cfg, &layout, 0).unwrap();
    let a = dci_bits(DciFormat::Format1A, 50, cellnav_lte::frame::DuplexMode::Fdd).unwrap();
    assert_eq!(a, 27);
    let code = cellnav_dsp::conv::ConvCode::new(7, &[0o133, 0o171, 0o165]).unwrap();
    let mut found = Vec::new();
    for level in [1usize, 2, 4, 8] {
        for first in (0..=layout.n_cce - level).step_by(level) {
            let s = &soft[72 * first..72 * (first + level)];
            let coded = cellnav_lte::rate_match::rate_dematch(s, a + 16);
            let bits = code.decode_tail_biting(&coded).unwrap();
            let crc = cellnav_dsp::crc::CRC16_LTE.compute_bits(&bits[..a]) as u16;
            let parity = bits[a..]
                .iter()
                .fold(0u16, |acc, &b| (acc << 1) | u16::from(b));
            let rnti = crc ^ parity;
            let re = dci_encode(&bits[..a], rnti, 72 * level).unwrap();
            let agree = re
                .iter()
                .zip(s)
                .filter(|(b, v)| (**b == 0) == (**v > 0.0))
                .count();
            if agree == re.len() {
                found.push((level, first, rnti, bits[..a].to_vec()));
            }
        }
    }
    eprintln!("{found:?}");
    // CCE 0 at L = 1 is the first half of the same L = 2 code word.
    assert_eq!(found.len(), 2);
    let (level, first, rnti, payload) = &found[1];
    assert_eq!((*level, *first, *rnti), (2, 0, 0x504a));
    assert_eq!(payload[0], 0, "format 0/1A flag: format 0");
    assert_eq!(
        dci_decode(&soft[..144], a, 0x504a).unwrap().as_ref(),
        Some(payload)
    );
    assert_eq!(dci_decode(&soft[..144], a, 0x504b).unwrap(), None);
}

/// The whole chain from samples, with a synthetic 50 kHz carrier offset on top of the
/// recording's own (SOURCE.md: cheap front-ends are tens of kHz off): cell search, MIB, then
/// every subframe of the 10 ms searched for system information.
#[test]
fn amarisoft_system_information_with_a_50_khz_offset() {
    use cellnav_lte::control::decode::find_system_information;
    let Some(x) = read_cf32("signal.1.92M.amar.dat") else {
        return;
    };
    for offset_hz in [0.0, 50e3, -50e3] {
        let y = mix(&x, offset_hz, 1.92e6);
        let cell = search_cell(&y, 128, &CellSearchConfig::default()).expect("cell found");
        let mib = decode_mib(&y, 128, &cell).expect("MIB decodes");
        let si = find_system_information(&y, 128, &cell, &mib).unwrap();
        let summary: Vec<(usize, bool, usize)> = si
            .iter()
            .map(|(sf, d)| (*sf, d.crc_ok, d.tbs_bits))
            .collect();
        eprintln!("offset {offset_hz} Hz: {summary:?}");
        assert_eq!(
            summary,
            [(2, true, 256), (5, true, 144)],
            "offset {offset_hz}"
        );
        let sib1 = cellnav_rrc::decode_bcch_dl_sch(&si[1].1.tb_bytes).expect("SIB1 decodes");
        assert!(matches!(sib1, cellnav_rrc::BcchDlSchMessage::Sib1(_)));
    }
}

/// Sample SNR (signal power over the 1.92 MHz band / white noise power) at which both SI
/// messages of the recording must still decode. Measured with this seed: both decode down to
/// -8 dB, where cell search itself starts to fail (-9 dB); 2 dB of margin.
const SI_MIN_SAMPLE_SNR_DB: f32 = -6.0;

/// The recording with white Gaussian noise added at [`SI_MIN_SAMPLE_SNR_DB`].
#[test]
fn amarisoft_system_information_in_added_noise() {
    use cellnav_lte::control::decode::find_system_information;
    use rand_chacha::ChaCha8Rng;
    use rand_core::{Rng, SeedableRng};
    let Some(x) = read_cf32("signal.1.92M.amar.dat") else {
        return;
    };
    let p = x.iter().map(|v| v.norm_sqr()).sum::<f32>() / x.len() as f32;
    let var = p / 10f32.powf(SI_MIN_SAMPLE_SNR_DB / 10.0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut uniform = || (rng.next_u32() as f32 + 0.5) / 4_294_967_296.0;
    let y: Vec<Complex32> = x
        .iter()
        .map(|v| {
            let (u, w) = (uniform(), uniform());
            v + Complex32::from_polar((-var * u.ln()).sqrt(), 2.0 * std::f32::consts::PI * w)
        })
        .collect();
    let cell = search_cell(&y, 128, &CellSearchConfig::default()).expect("cell found");
    let mib = decode_mib(&y, 128, &cell).expect("MIB decodes");
    let si = find_system_information(&y, 128, &cell, &mib).unwrap();
    let summary: Vec<(usize, bool)> = si.iter().map(|(sf, d)| (*sf, d.crc_ok)).collect();
    assert_eq!(summary, [(2, true), (5, true)]);
}
