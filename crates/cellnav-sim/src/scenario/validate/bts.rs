//! Validation of `[[bts]]` tables and their sectors.
//!
//! Rules:
//! - site ids follow [`check_id`] and are unique;
//! - `position_m` components within +-1e7 m ([`MAX_COORDINATE_M`]); `1e6 <= carrier_hz <= 1e11`; `-50 <= tx_power_dbm <= 100`;
//! - a valid `clock`; `|initial_bias_s| <= 1e-3`; `|initial_drift| <= 1e-4`;
//! - CDMA sites carry PN offsets (`0..=511`) and no LTE field; LTE sites carry PCIs
//!   (`0..=503`), and `lte_bandwidth_mhz` (if given) is one of Table 4's, `lte_ports` one of
//!   1, 2, 4;
//! - a site without `sectors` has its code (`pn_offset` / `pci`) at site level; a site with
//!   sectors has it in every sector and not at site level; at most 255 sectors;
//! - sectors: finite `azimuth_deg`, `0 < beamwidth_deg <= 360`;
//! - a PN offset or PCI is used once per carrier frequency of a system (it is what tells
//!   transmitters apart on the air).

use std::collections::HashMap;

use cellnav_estimation::clock::ClockModel;
use cellnav_estimation::ranging::{CDMA_CHIP_S, LTE_SSS_BANDWIDTH_HZ};

use super::{check_id, clock_model};
use crate::SimError;
use crate::error::ErrCtx;
use crate::link::RangingModel;
use crate::measurement::{SitePrior, TransmitterInfo, TxId};
use crate::scenario::bts::{
    KnowledgeName, LTE_SUBCARRIER_SPACING_HZ, MAX_PCI, MAX_PN_OFFSET, PositionKnowledge,
    lte_subcarriers_used,
};
use crate::scenario::{BtsConfig, Scenario, System};
use crate::trajectory::MAX_COORDINATE_M;

/// Default LTE allocated bandwidth (MHz) when `lte_bandwidth_mhz` is absent.
pub const DEFAULT_LTE_BANDWIDTH_MHZ: f64 = 20.0;
/// Default number of LTE antenna ports.
pub const DEFAULT_LTE_PORTS: u8 = 2;

/// One transmitter, resolved.
#[derive(Debug, Clone)]
pub(crate) struct ResolvedTx {
    pub(crate) info: TransmitterInfo,
    /// Index of its site in `Scenario::bts`.
    pub(crate) site: usize,
    pub(crate) ranging: RangingModel,
    pub(crate) cn0_min_db_hz: f64,
}

/// Checks every site; returns the site clocks and the transmitters in site, sector order.
pub(crate) fn resolve_bts(
    s: &Scenario,
    ctx: &ErrCtx<'_>,
) -> Result<(Vec<ClockModel>, Vec<ResolvedTx>), SimError> {
    let mut clocks = Vec::with_capacity(s.bts.len());
    let mut txs = Vec::new();
    // (system, carrier bits, code) -> "bts[i].sectors[j]"
    let mut codes: HashMap<(System, u64, u16), String> = HashMap::new();
    for (i, b) in s.bts.iter().enumerate() {
        let path = format!("bts[{i}]");
        check_id(&b.id)
            .map_err(|r| ctx.value(&format!("{path}.id"), format!("\"{}\"", b.id), r))?;
        if let Some(j) = s.bts[..i].iter().position(|o| o.id == b.id) {
            return Err(ctx.invalid(
                &format!("{path}.id"),
                format!("duplicate site id \"{}\" (also bts[{j}])", b.id),
            ));
        }
        ctx.vec3_within(
            &format!("{path}.position_m"),
            &b.position_m,
            MAX_COORDINATE_M,
        )?;
        ctx.in_range(&format!("{path}.carrier_hz"), b.carrier_hz, 1e6, 1e11)?;
        ctx.in_range(
            &format!("{path}.tx_power_dbm"),
            b.tx_power_dbm,
            -50.0,
            100.0,
        )?;
        let clock = clock_model(&b.clock, ctx, &format!("{path}.clock"))?;
        if let Some(v) = b.initial_bias_s {
            ctx.in_range(&format!("{path}.initial_bias_s"), v, -1e-3, 1e-3)?;
        }
        if let Some(v) = b.initial_drift {
            ctx.in_range(&format!("{path}.initial_drift"), v, -1e-4, 1e-4)?;
        }
        let (ranging, bandwidth_hz, cn0_min) = system_fields(s, b, ctx, &path)?;
        let n_sectors = b.sectors.len().max(1);
        if n_sectors > usize::from(u8::MAX) {
            return Err(ctx.value(
                &format!("{path}.sectors"),
                b.sectors.len(),
                "at most 255 sectors",
            ));
        }
        if !b.sectors.is_empty() && (b.pn_offset.is_some() || b.pci.is_some()) {
            return Err(ctx.invalid(
                &path,
                "a site with sectors gives pn_offset / pci in each sector, not at site level",
            ));
        }
        let prior = site_prior(b, ctx, &path)?;
        for k in 0..n_sectors {
            let sector = b.sectors.get(k);
            let spath = if sector.is_some() {
                format!("{path}.sectors[{k}]")
            } else {
                path.clone()
            };
            let (pn, pci) = sector.map_or((b.pn_offset, b.pci), |c| (c.pn_offset, c.pci));
            let code = sector_code(b.system, pn, pci, ctx, &spath)?;
            let key = (b.system, b.carrier_hz.to_bits(), code);
            if let Some(other) = codes.get(&key) {
                let (what, field) = match b.system {
                    System::Cdma => ("PN offset", "pn_offset"),
                    System::Lte => ("PCI", "pci"),
                };
                return Err(ctx.invalid(
                    &format!("{spath}.{field}"),
                    format!(
                        "{what} {code} on {} Hz is already used by {other}",
                        b.carrier_hz
                    ),
                ));
            }
            codes.insert(key, spath.clone());
            let (azimuth_deg, beamwidth_deg) = match sector {
                Some(c) => {
                    ctx.finite(&format!("{spath}.azimuth_deg"), c.azimuth_deg)?;
                    ctx.positive(&format!("{spath}.beamwidth_deg"), c.beamwidth_deg)?;
                    ctx.in_range(
                        &format!("{spath}.beamwidth_deg"),
                        c.beamwidth_deg,
                        0.0,
                        360.0,
                    )?;
                    (Some(c.azimuth_deg), Some(c.beamwidth_deg))
                }
                None => (None, None),
            };
            txs.push(ResolvedTx {
                info: TransmitterInfo {
                    tx: TxId {
                        site: b.id.clone(),
                        sector: u8::try_from(k).unwrap_or(u8::MAX),
                    },
                    system: b.system,
                    position_m: b.position_m,
                    carrier_hz: b.carrier_hz,
                    pn_offset: pn,
                    pci,
                    clock,
                    bandwidth_hz,
                    tx_power_dbm: b.tx_power_dbm,
                    azimuth_deg,
                    beamwidth_deg,
                    lte_ports: (b.system == System::Lte)
                        .then(|| b.lte_ports.unwrap_or(DEFAULT_LTE_PORTS)),
                    prior,
                },
                site: i,
                ranging,
                cn0_min_db_hz: cn0_min,
            });
        }
        clocks.push(clock);
    }
    Ok((clocks, txs))
}

/// The prior of a site position from its `position_prior`.
fn site_prior(b: &BtsConfig, ctx: &ErrCtx<'_>, path: &str) -> Result<SitePrior, SimError> {
    Ok(match b.position_prior {
        PositionKnowledge::Named(KnowledgeName::Surveyed) => SitePrior::Surveyed,
        PositionKnowledge::Named(KnowledgeName::None) => SitePrior::None,
        PositionKnowledge::Database(d) => {
            let f = format!("{path}.position_prior");
            ctx.finite(&format!("{f}.offset_m"), d.offset_m)?;
            ctx.in_range(&format!("{f}.offset_m"), d.offset_m, 0.0, 1e5)?;
            ctx.finite(&format!("{f}.bearing_deg"), d.bearing_deg)?;
            ctx.positive(&format!("{f}.sigma_m"), d.sigma_m)?;
            let a = d.bearing_deg.to_radians();
            let [e, n, u] = b.position_m;
            SitePrior::Coarse {
                position_m: [e + d.offset_m * a.sin(), n + d.offset_m * a.cos(), u],
                sigma_m: d.sigma_m,
            }
        }
    })
}

/// The system-specific fields of a site: its DLL model, ranging bandwidth and threshold.
fn system_fields(
    s: &Scenario,
    b: &BtsConfig,
    ctx: &ErrCtx<'_>,
    path: &str,
) -> Result<(RangingModel, f64, f64), SimError> {
    match b.system {
        System::Cdma => {
            for (field, present) in [
                ("lte_bandwidth_mhz", b.lte_bandwidth_mhz.is_some()),
                ("crs_timing", b.crs_timing.is_some()),
                ("lte_ports", b.lte_ports.is_some()),
                ("pci", b.pci.is_some()),
            ] {
                if present {
                    return Err(
                        ctx.invalid(&format!("{path}.{field}"), "only applies to LTE sites")
                    );
                }
            }
            let dll = s.receiver.cdma.dll();
            Ok((
                RangingModel::Cdma(dll),
                1.0 / CDMA_CHIP_S,
                s.receiver.cdma.cn0_min_db_hz,
            ))
        }
        System::Lte => {
            if b.pn_offset.is_some() {
                return Err(ctx.invalid(&format!("{path}.pn_offset"), "only applies to CDMA sites"));
            }
            let w_mhz = b.lte_bandwidth_mhz.unwrap_or(DEFAULT_LTE_BANDWIDTH_MHZ);
            let n_r = lte_subcarriers_used(w_mhz).ok_or_else(|| {
                ctx.value(
                    &format!("{path}.lte_bandwidth_mhz"),
                    w_mhz,
                    "must be one of Table 4's 1.4, 3, 5, 10, 15, 20 MHz",
                )
            })?;
            if let Some(p) = b.lte_ports.filter(|p| !matches!(p, 1 | 2 | 4)) {
                return Err(ctx.value(&format!("{path}.lte_ports"), p, "must be 1, 2 or 4"));
            }
            let w_hz = if b.crs_timing.unwrap_or(true) {
                f64::from(n_r) * LTE_SUBCARRIER_SPACING_HZ
            } else {
                LTE_SSS_BANDWIDTH_HZ
            };
            let dll = s.receiver.lte.dll(w_hz);
            Ok((RangingModel::Lte(dll), w_hz, s.receiver.lte.cn0_min_db_hz))
        }
    }
}

/// The PN offset or PCI of a sector, checked for presence and range.
fn sector_code(
    system: System,
    pn: Option<u16>,
    pci: Option<u16>,
    ctx: &ErrCtx<'_>,
    path: &str,
) -> Result<u16, SimError> {
    let (code, other, field, other_field, max) = match system {
        System::Cdma => (pn, pci, "pn_offset", "pci", MAX_PN_OFFSET),
        System::Lte => (pci, pn, "pci", "pn_offset", MAX_PCI),
    };
    if other.is_some() {
        return Err(ctx.invalid(
            &format!("{path}.{other_field}"),
            format!("does not apply to a {system} transmitter (use {field})"),
        ));
    }
    let code = code.ok_or_else(|| ctx.invalid(&format!("{path}.{field}"), "missing"))?;
    if code > max {
        return Err(ctx.value(
            &format!("{path}.{field}"),
            code,
            &format!("must be in 0..={max}"),
        ));
    }
    Ok(code)
}

#[cfg(test)]
mod tests {
    use crate::scenario::Scenario;

    const BASE: &str = r#"
        name = "b"
        duration_s = 1
        seed = 1
        origin = { lat_deg = 33.9, lon_deg = -117.3 }
    "#;

    fn parse(extra: &str) -> Result<Scenario, String> {
        Scenario::from_toml_str(&format!("{BASE}\n{extra}"), "b.toml").map_err(|e| e.to_string())
    }

    fn site(id: &str, system: &str, body: &str) -> String {
        format!(
            "[[bts]]\nid = \"{id}\"\nsystem = \"{system}\"\nposition_m = [0, 0, 30]\ncarrier_hz = 882.75e6\n{body}\n"
        )
    }

    #[test]
    fn codes_are_required_ranged_and_unique_per_carrier() {
        let e = parse(&site("a", "cdma", "")).expect_err("missing PN");
        assert!(e.contains("bts[0].pn_offset: missing"), "{e}");
        let e = parse(&site("a", "cdma", "pn_offset = 600")).expect_err("range");
        assert!(
            e.contains("bts[0].pn_offset = 600: must be in 0..=511"),
            "{e}"
        );
        let e = parse(&site("a", "lte", "pci = 504")).expect_err("range");
        assert!(e.contains("bts[0].pci = 504"), "{e}");
        let two = format!(
            "{}{}",
            site("a", "cdma", "pn_offset = 4"),
            site("b", "cdma", "pn_offset = 4")
        );
        let e = parse(&two).expect_err("duplicate");
        assert!(
            e.contains("bts[1].pn_offset: PN offset 4 on 882750000 Hz is already used by bts[0]"),
            "{e}"
        );
        let other_carrier = two.replacen("carrier_hz = 882.75e6", "carrier_hz = 883.98e6", 1);
        assert!(parse(&other_carrier).is_ok());
        let e = parse(&site("a", "cdma", "pci = 4")).expect_err("wrong system");
        assert!(e.contains("bts[0].pci: only applies to LTE sites"), "{e}");
        let e = parse(&format!(
            "{}{}",
            site("a", "cdma", "pn_offset = 1"),
            site("a", "cdma", "pn_offset = 2")
        ))
        .expect_err("dup id");
        assert!(e.contains("bts[1].id: duplicate site id \"a\""), "{e}");
    }

    #[test]
    fn sectors_and_lte_fields() {
        let body = "[[bts.sectors]]\npn_offset = 10\nazimuth_deg = 0\n[[bts.sectors]]\npn_offset = 10\nazimuth_deg = 120\n";
        let e = parse(&site("a", "cdma", body)).expect_err("same PN twice");
        assert!(e.contains("bts[0].sectors[1].pn_offset"), "{e}");
        let body = "pn_offset = 3\n[[bts.sectors]]\npn_offset = 10\nazimuth_deg = 0\n";
        assert!(parse(&site("a", "cdma", body)).is_err());
        let body = "[[bts.sectors]]\npn_offset = 10\nazimuth_deg = 0\nbeamwidth_deg = 0\n";
        let e = parse(&site("a", "cdma", body)).expect_err("beamwidth");
        assert!(e.contains("bts[0].sectors[0].beamwidth_deg = 0"), "{e}");
        let e = parse(&site("a", "lte", "pci = 1\nlte_bandwidth_mhz = 7")).expect_err("table 4");
        assert!(e.contains("bts[0].lte_bandwidth_mhz = 7"), "{e}");
        let e = parse(&site("a", "lte", "pci = 1\nlte_ports = 3")).expect_err("ports");
        assert!(e.contains("bts[0].lte_ports = 3"), "{e}");
        let e =
            parse(&site("a", "cdma", "pn_offset = 1\ncrs_timing = false")).expect_err("lte only");
        assert!(
            e.contains("bts[0].crs_timing: only applies to LTE sites"),
            "{e}"
        );
        let e = parse(&site("a", "cdma", "pn_offset = 1\nclock = \"ocxo9\"")).expect_err("preset");
        assert!(
            e.contains("bts[0].clock: unknown preset \"ocxo9\" (expected one of ocxo_table2_row1"),
            "{e}"
        );
        let e = parse(&site("a", "cdma", "pn_offset = 1\ncarrier_hz = -1")).expect_err("dup key");
        assert!(e.starts_with("b.toml: "), "{e}");
    }

    #[test]
    fn lte_bandwidth_follows_timing_mode() {
        let s = parse(&format!(
            "{}{}",
            site("crs", "lte", "pci = 216\nlte_bandwidth_mhz = 10"),
            site("sss", "lte", "pci = 217\ncrs_timing = false")
        ))
        .expect("valid");
        let r = super::super::resolve(&s).expect("valid");
        assert_eq!(r.transmitters[0].info.bandwidth_hz, 600.0 * 15e3);
        assert_eq!(r.transmitters[1].info.bandwidth_hz, 930e3);
        assert_eq!(r.transmitters[1].info.lte_ports, Some(2));
        assert_eq!(r.transmitters[0].info.tx.to_string(), "crs/0");
    }
}
