//! PHICH groups and their resource-element groups (TS 36.211 §6.9, §6.9.3), which the PDCCH
//! must leave free. HI encoding itself is not implemented (a navigation receiver does not need
//! the HARQ indicators).
//!
//! Groups (§6.9): `N_group = ceil(N_g N_RB / 8)` for the normal CP, twice that for the
//! extended CP, `N_g` from the MIB; in a TDD subframe `i`, `m_i N_group` (Table 6.9-1).
//! Mapping units: one per group (normal CP), one per pair of groups (extended CP). Unit `m'` takes three REGs `i = 0, 1, 2` in symbols `l'_i` (normal
//! duration: `l'_i = 0`; extended duration in a non-MBSFN subframe: `l'_i = i`,
//! Table 6.9.3-1), REG number
//! `n_i = (floor(N_ID^cell n_{l'_i} / n_{l'_0}) + m' + floor(i n_{l'_i} / 3)) mod n_{l'_i}`
//! among the `n_{l'}` REGs of symbol `l'` not used by the PCFICH, numbered from the lowest
//! frequency.

use super::pcfich::pcfich_regs;
use super::reg::{Reg, symbol_regs};
use super::{ControlConfig, FrameStructure};
use crate::error::LteError;
use crate::mib::{PhichDuration, PhichResource};
use crate::ofdm::CyclicPrefix;

/// `N_g` as the fraction `(numerator, denominator)`.
fn ng_fraction(ng: PhichResource) -> (usize, usize) {
    match ng {
        PhichResource::OneSixth => (1, 6),
        PhichResource::Half => (1, 2),
        PhichResource::One => (1, 1),
        PhichResource::Two => (2, 1),
    }
}

/// TS 36.211 Table 6.9-1: `m_i` per subframe of each TDD uplink-downlink configuration (0 in
/// the uplink subframes, which carry no PHICH).
const PHICH_M: [[u8; 10]; 7] = [
    [2, 1, 0, 0, 0, 2, 1, 0, 0, 0],
    [0, 1, 0, 0, 1, 0, 1, 0, 0, 1],
    [0, 0, 0, 1, 0, 0, 0, 0, 1, 0],
    [1, 0, 0, 0, 0, 0, 0, 0, 1, 1],
    [0, 0, 0, 0, 0, 0, 0, 0, 1, 1],
    [0, 0, 0, 0, 0, 0, 0, 0, 1, 0],
    [1, 1, 0, 0, 0, 1, 1, 0, 0, 1],
];

/// The factor `m_i` of the PHICH group count in subframe `subframe`: 1 for FDD, Table 6.9-1
/// for TDD.
pub fn phich_m(frame: FrameStructure, subframe: usize) -> usize {
    match frame {
        FrameStructure::Fdd => 1,
        FrameStructure::Tdd(c) => usize::from(PHICH_M[usize::from(c.number())][subframe % 10]),
    }
}

/// Number of PHICH groups `N_group^PHICH` (§6.9) of an FDD subframe (of a TDD subframe:
/// times [`phich_m`]).
pub fn phich_groups(cfg: &ControlConfig) -> usize {
    let (num, den) = ng_fraction(cfg.phich_resource);
    let base = (num * cfg.n_rb).div_ceil(8 * den);
    match cfg.cp {
        CyclicPrefix::Normal => base,
        CyclicPrefix::Extended => 2 * base,
    }
}

/// Symbols the PHICH spans (Table 6.9.3-1, non-MBSFN): 1 (normal duration) or 3 (extended).
pub fn phich_symbols(cfg: &ControlConfig) -> usize {
    match cfg.phich_duration {
        PhichDuration::Normal => 1,
        PhichDuration::Extended => 3,
    }
}

/// Every PHICH REG of the cell in subframe `subframe`, mapping unit by unit (three REGs each,
/// `i = 0, 1, 2`).
pub fn phich_regs(cfg: &ControlConfig, subframe: usize) -> Result<Vec<Reg>, LteError> {
    let pcfich = pcfich_regs(cfg)?;
    let free: Vec<Vec<Reg>> = (0..phich_symbols(cfg))
        .map(|l| {
            Ok(symbol_regs(cfg, l)?
                .into_iter()
                .filter(|r| !pcfich.contains(r))
                .collect())
        })
        .collect::<Result<_, LteError>>()?;
    let groups = phich_m(cfg.frame, subframe) * phich_groups(cfg);
    let units = match cfg.cp {
        CyclicPrefix::Normal => groups,
        CyclicPrefix::Extended => groups / 2,
    };
    let n0 = free[0].len();
    let id = cfg.cell_id as usize;
    let mut out = Vec::with_capacity(3 * units);
    for m in 0..units {
        for i in 0..3 {
            let l = if phich_symbols(cfg) == 1 { 0 } else { i };
            let n = free[l].len();
            let idx = (id * n / n0 + m + i * n / 3) % n;
            out.push(free[l][idx]);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(n_rb: usize, ng: PhichResource, cp: CyclicPrefix) -> ControlConfig {
        ControlConfig {
            cell_id: 150,
            n_rb,
            n_ports: 2,
            cp,
            phich_duration: PhichDuration::Normal,
            phich_resource: ng,
            frame: FrameStructure::Fdd,
        }
    }

    #[test]
    fn group_counts() {
        let n = CyclicPrefix::Normal;
        assert_eq!(phich_groups(&cfg(50, PhichResource::One, n)), 7);
        assert_eq!(phich_groups(&cfg(6, PhichResource::One, n)), 1);
        assert_eq!(phich_groups(&cfg(100, PhichResource::Two, n)), 25);
        assert_eq!(phich_groups(&cfg(25, PhichResource::OneSixth, n)), 1);
        assert_eq!(
            phich_groups(&cfg(25, PhichResource::Half, CyclicPrefix::Extended)),
            4
        );
    }

    #[test]
    fn regs_are_distinct_and_avoid_the_pcfich() {
        for duration in [PhichDuration::Normal, PhichDuration::Extended] {
            let c = ControlConfig {
                phich_duration: duration,
                ..cfg(50, PhichResource::Two, CyclicPrefix::Normal)
            };
            let r = phich_regs(&c, 0).unwrap();
            assert_eq!(r.len(), 3 * 13);
            let pcfich = pcfich_regs(&c).unwrap();
            assert!(r.iter().all(|g| !pcfich.contains(g)));
            for (i, a) in r.iter().enumerate() {
                assert!(
                    r[i + 1..].iter().all(|b| b != a),
                    "{duration:?} duplicate {a:?}"
                );
            }
            if duration == PhichDuration::Extended {
                assert_eq!((r[0].l, r[1].l, r[2].l), (0, 1, 2));
            }
        }
        // Normal duration, 50 RB, cell 150: 100 REGs in symbol 0, 96 free of the PCFICH;
        // unit 0: n_i = (150 + 32 i) mod 96 = 54, 86, 22 among the free REGs.
        let c = cfg(50, PhichResource::One, CyclicPrefix::Normal);
        let r = phich_regs(&c, 0).unwrap();
        let pcfich = pcfich_regs(&c).unwrap();
        let free: Vec<Reg> = symbol_regs(&c, 0)
            .unwrap()
            .into_iter()
            .filter(|g| !pcfich.contains(g))
            .collect();
        assert_eq!(free.len(), 96);
        assert_eq!((r[0], r[1], r[2]), (free[54], free[86], free[22]));
    }

    #[test]
    fn tdd_groups_follow_table_6_9_1() {
        use crate::frame::UlDlConfig;
        let fdd = cfg(100, PhichResource::One, CyclicPrefix::Normal);
        let tdd = |n: u8| ControlConfig {
            frame: FrameStructure::Tdd(UlDlConfig::new(n).unwrap()),
            ..fdd
        };
        // 13 groups of three REGs in FDD; configuration 0 doubles them in subframes 0 and 5,
        // configuration 2 has none there (its PHICH is in subframes 3 and 8).
        assert_eq!(phich_regs(&fdd, 5).unwrap().len(), 39);
        assert_eq!(phich_regs(&tdd(0), 5).unwrap().len(), 78);
        assert_eq!(phich_regs(&tdd(0), 6).unwrap().len(), 39);
        assert_eq!(phich_regs(&tdd(2), 5).unwrap().len(), 0);
        assert_eq!(phich_regs(&tdd(2), 8).unwrap().len(), 39);
        assert_eq!(phich_regs(&tdd(6), 5).unwrap().len(), 39);
        // Every downlink subframe of every configuration has m_i in 0..=2, uplink ones 0.
        for n in 0..=6u8 {
            let c = UlDlConfig::new(n).unwrap();
            for sf in 0..10 {
                let m = phich_m(FrameStructure::Tdd(c), sf);
                assert!(m <= 2);
                if c.subframe_kind(sf) == crate::frame::SubframeKind::Uplink {
                    assert_eq!(m, 0, "configuration {n} subframe {sf}");
                }
            }
        }
        assert_eq!(
            super::super::tdd_hypotheses(5)
                .iter()
                .map(|c| phich_m(FrameStructure::Tdd(*c), 5))
                .collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
    }
}
