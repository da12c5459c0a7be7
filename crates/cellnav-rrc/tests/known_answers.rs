//! Known-answer decodes of SIB1: a published test vector and the real recording.

use cellnav_rrc::{BcchDlSchMessage, SibType, decode_bcch_dl_sch};

/// SIB1 test vector of libLTE (the predecessor of srsRAN), file
/// `lte/rrc/lib/messages/test/bcch_dlsch_test.c` of the srsran/srsRAN_4G history: an 18-octet
/// (144-bit) transport block. The source prints the fields but does not state them, so the
/// expected values below were derived by hand from the TS 36.331 §6.2.2 ASN.1, bit by bit:
///
/// ```text
/// bit  field                         bits                   value
///   0  BCCH-DL-SCH-MessageType       0                      c1
///   1  c1                            1                      systemInformationBlockType1
///   2  p-Max, tdd-Config, nonCritExt 000                    all absent
///   5  csg-Identity present          0
///   6  plmn-IdentityList size - 1    000                    1 PLMN
///   9  mcc present                   1
///  10  mcc                           0010 0001 0100         2 1 4
///  22  mnc size - 2                  0                      2 digits
///  23  mnc                           0000 0001              0 1
///  31  cellReservedForOperatorUse    1                      notReserved
///  32  trackingAreaCode              0000001000001011       0x020B
///  48  cellIdentity (28 bits)        0001010001001010001100000001   0x144A301
///  76  cellBarred                    1                      notBarred
///  77  intraFreqReselection          0                      allowed
///  78  csg-Indication                0                      false
///  79  q-RxLevMinOffset present      0
///  80  q-RxLevMin - (-70)            001010                 -60 (-120 dBm)
///  86  freqBandIndicator - 1         000010                 band 3
///  92  schedulingInfoList size - 1   00001                  2 SI messages
///  97  si-Periodicity                001                    rf16
/// 100  sib-MappingInfo size          00001                  1
/// 105  SIB-Type (ext bit, index)     0 0000                 sibType3
/// 110  si-Periodicity                011                    rf64
/// 113  sib-MappingInfo size          00001                  1
/// 118  SIB-Type                      0 0011                 sibType6
/// 123  si-WindowLength               110                    ms40
/// 126  systemInfoValueTag            01000                  8
/// 131  padding                       0...
/// ```
/// MCC 214 is Spain and band 3 (1800 MHz) is used there, a plausibility check of the
/// derivation beyond the all-zero padding.
const LIBLTE_SIB1: [u8; 18] = [
    0x40, 0x48, 0x50, 0x03, 0x02, 0x0b, 0x14, 0x4a, 0x30, 0x18, 0x28, 0x20, 0x90, 0x81, 0x84, 0x79,
    0x00, 0x00,
];

#[test]
fn liblte_sib1_decodes_to_its_fields() {
    let BcchDlSchMessage::Sib1(s) = decode_bcch_dl_sch(&LIBLTE_SIB1).unwrap() else {
        panic!("expected SIB1")
    };
    assert_eq!(s.mcc_mnc(), vec![("214".to_string(), "01".to_string())]);
    assert!(!s.plmns[0].reserved_for_operator_use);
    assert_eq!(s.tac, 0x020B);
    assert_eq!(s.cell_identity, 0x144A301);
    assert!(!s.cell_barred && s.intra_freq_reselection_allowed && !s.csg_indication);
    assert_eq!(s.csg_identity, None);
    assert_eq!(s.q_rx_lev_min, -60);
    assert_eq!(
        (s.q_rx_lev_min_offset, s.p_max_dbm, s.tdd_config),
        (None, None, None)
    );
    assert_eq!(s.freq_band, 3);
    assert_eq!(s.scheduling.len(), 2);
    assert_eq!(
        (
            s.scheduling[0].periodicity_rf,
            s.scheduling[0].sib_types.as_slice()
        ),
        (16, &[SibType::Sib(3)][..])
    );
    assert_eq!(
        (
            s.scheduling[1].periodicity_rf,
            s.scheduling[1].sib_types.as_slice()
        ),
        (64, &[SibType::Sib(6)][..])
    );
    assert_eq!((s.si_window_ms, s.system_info_value_tag), (40, 8));
    assert_eq!(s.non_critical_extension, None);
    assert_eq!(s.sib4_location(), None, "this cell schedules no SIB4");
    // SI-2 (SIB6): x = 1 * 40 ms -> frame 4, subframe 0 of every 64.
    let loc = s.sib_location(6).unwrap();
    assert_eq!(
        (
            loc.si_index,
            loc.window_start_sfn_mod_t,
            loc.window_start_subframe
        ),
        (1, 4, 0)
    );
    // Re-encoding reproduces the transport block exactly.
    assert_eq!(
        BcchDlSchMessage::Sib1(s.clone())
            .encode_transport_block(144)
            .unwrap(),
        LIBLTE_SIB1
    );
    let text = s.to_string();
    assert!(
        text.contains("PLMN 214-01")
            && text.contains("TAC 523 (0x020b)")
            && text.contains("0x144a301"),
        "{text}"
    );
}

#[test]
fn corrupted_digit_names_field_and_offset() {
    // The first MCC digit occupies bits 10..14 (see the table above); 0b1111 is not a digit.
    let mut bytes = LIBLTE_SIB1;
    bytes[1] |= 0b0011_1100;
    let err = decode_bcch_dl_sch(&bytes).unwrap_err();
    assert_eq!(
        err,
        cellnav_rrc::RrcError::InvalidValue {
            field: "mcc",
            bit_offset: 10,
            value: 15,
            max: 9
        }
    );
    // Cut inside cellIdentity (bits 48..76): truncated, naming the field and where it started.
    let err = decode_bcch_dl_sch(&LIBLTE_SIB1[..8]).unwrap_err();
    assert_eq!(
        err,
        cellnav_rrc::RrcError::Truncated {
            field: "cellIdentity",
            bit_offset: 48,
            needed: 28,
            available: 16
        }
    );
}

/// The two SI-RNTI transport blocks of the real recording `signal.1.92M.amar.dat` (SOURCE.md
/// in the shared data folder: a commercial eNodeB implementation, PCI 1, 6 PRB), as decoded
/// with a good CRC-24A by `cellnav-lte`'s PDSCH chain (test `amarisoft_si_rnti_dci_1a` in
/// `crates/cellnav-lte/tests/control_real.rs`): SIB1 in subframe 5 (TBS 144); the
/// SystemInformation of subframe 2 is in `known_answers_si.rs`. The octets are copied here so
/// this crate's test does not depend on the physical layer.
///
/// SIB1 fields derived by hand from the ASN.1, as for [`LIBLTE_SIB1`]:
/// ```text
/// bit  field                         bits                           value
///   2  p-Max, tdd-Config, nonCritExt 100                            p-Max present
///   6  plmn-IdentityList size - 1    000                            1 PLMN
///   9  mcc present, mcc              1 0000 0000 0001               001
///  22  mnc size - 2, mnc             0 0000 0001                    01
///  31  cellReservedForOperatorUse    1                              notReserved
///  32  trackingAreaCode              0000000000000001               1
///  48  cellIdentity                  0001101000101101010000000001   0x1A2D401
///  76  cellBarred, intraFreq, csg    1 0 0                          notBarred, allowed, false
///  79  q-RxLevMinOffset present      0
///  80  q-RxLevMin - (-70)            000000                         -70 (-140 dBm)
///  86  p-Max - (-30)                 101000                         10 dBm
///  92  freqBandIndicator - 1         000110                         band 7
///  98  schedulingInfoList size - 1   00000                          1 SI message
/// 103  si-Periodicity, mapping size  001 00001                      rf16, 1 SIB
/// 111  SIB-Type                      0 0000                         sibType3
/// 116  si-WindowLength               110                            ms40
/// 119  systemInfoValueTag            01000                          8
/// 124  padding                       0 x 20
/// ```
/// The SI message of subframe 2 is consistent with it: SI-1 (SIB2 + SIB3), whose window
/// opens at subframe 0 of frames with SFN mod 16 = 0, and the MIB gives SFN 656 = 41 * 16.
const AMAR_SIB1: &str = "6040040300011a2d4018028180420c800000";

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn real_recording_sib1_decodes() {
    let bytes = hex(AMAR_SIB1);
    let BcchDlSchMessage::Sib1(s) = decode_bcch_dl_sch(&bytes).unwrap() else {
        panic!("expected SIB1")
    };
    assert_eq!(s.mcc_mnc(), vec![("001".to_string(), "01".to_string())]);
    assert_eq!((s.tac, s.cell_identity, s.freq_band), (1, 0x1A2D401, 7));
    assert!(!s.cell_barred && s.intra_freq_reselection_allowed && !s.csg_indication);
    assert_eq!(
        (s.q_rx_lev_min, s.p_max_dbm, s.q_rx_lev_min_offset),
        (-70, Some(10), None)
    );
    assert_eq!(s.scheduling.len(), 1);
    assert_eq!(
        (
            s.scheduling[0].periodicity_rf,
            s.scheduling[0].sib_types.as_slice()
        ),
        (16, &[SibType::Sib(3)][..])
    );
    assert_eq!(
        (s.si_window_ms, s.system_info_value_tag, s.tdd_config),
        (40, 8, None)
    );
    assert_eq!(
        s.sib4_location(),
        None,
        "a lone test cell: no SIB4 scheduled"
    );
    let sib2 = s.sib_location(2).unwrap();
    assert_eq!(
        (
            sib2.si_index,
            sib2.window_start_sfn_mod_t,
            sib2.window_start_subframe
        ),
        (0, 0, 0)
    );
    assert_eq!(
        656 % u32::from(sib2.periodicity_rf),
        u32::from(sib2.window_start_sfn_mod_t)
    );
    assert_eq!(
        BcchDlSchMessage::Sib1(s)
            .encode_transport_block(144)
            .unwrap(),
        bytes
    );
}

/// The SIB1 of a real TDD cell (band 38/41, 2585 MHz) that LTE-Cell-Scanner's authors decoded
/// from a HackRF capture (`../shared/data/lte/hackrf/f2585_sib1.per`, skipped when absent). Its
/// first fields as `SOURCE.md` there states them: PLMN 460-00, TAC 4391, cellIdentity
/// 19031041 (0x1226401), tdd-Config present.
#[test]
fn real_tdd_sib1_from_a_hackrf_capture_decodes() {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/lte/hackrf/f2585_sib1.per");
    let Ok(bytes) = std::fs::read(&p) else {
        eprintln!("skipping: {} not found", p.display());
        return;
    };
    assert_eq!(bytes, hex("7051800111271226401823594242041127db"));
    let BcchDlSchMessage::Sib1(s) = decode_bcch_dl_sch(&bytes).expect("SIB1") else {
        panic!("not a SIB1");
    };
    let plmn = &s.plmns[0].identity;
    assert_eq!(
        (plmn.mcc, plmn.mnc.as_slice()),
        (Some([4, 6, 0]), &[0u8, 0][..])
    );
    assert_eq!((s.tac, s.cell_identity), (4391, 19_031_041));
    let t = s.tdd_config.expect("tdd-Config");
    assert!(
        t.subframe_assignment <= 6 && t.special_subframe_patterns <= 8,
        "{t:?}"
    );
    eprintln!("tdd-Config {t:?}, band {}", s.freq_band);
}
