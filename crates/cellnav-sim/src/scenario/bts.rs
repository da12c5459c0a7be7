//! Base stations in a scenario: `[[bts]]` and `[[bts.sectors]]` tables, and oscillator
//! specifications shared with vehicles.

use cellnav_estimation::clock::{ClockModel, ClockPreset};
use serde::{Deserialize, Serialize};

/// Cellular system of a transmitter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum System {
    /// cdma2000 (IS-95) forward link, tracked on the pilot (chapter Section 5).
    Cdma,
    /// LTE downlink, tracked on the SSS, optionally CRS-aided (chapter Section 6).
    Lte,
}

impl std::fmt::Display for System {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Cdma => "cdma",
            Self::Lte => "lte",
        })
    }
}

/// An oscillator: a preset name (`"ocxo_table2_row1"`, ...) or explicit power-law
/// coefficients `{ h0, h_minus2 }` (chapter Section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ClockSpec {
    /// A [`ClockPreset`] by its snake_case name; see [`CLOCK_PRESET_NAMES`].
    Preset(String),
    /// Explicit coefficients.
    Coefficients(ClockCoefficients),
}

/// Explicit two-state clock coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockCoefficients {
    /// White frequency coefficient `h0` (s), `>= 0`.
    pub h0: f64,
    /// Random-walk frequency coefficient `h_-2` (1/s), `>= 0`.
    pub h_minus2: f64,
}

/// The preset names accepted by [`ClockSpec::Preset`], in [`ClockPreset::ALL`] order.
pub const CLOCK_PRESET_NAMES: [&str; 5] = [
    "ocxo_table2_row1",
    "ocxo_table2_row2",
    "ocxo_table2_row3",
    "tcxo",
    "gps_disciplined",
];

impl ClockSpec {
    /// The preset of a name, through the preset's own serde names.
    pub fn preset_from_name(name: &str) -> Option<ClockPreset> {
        use serde::de::IntoDeserializer;
        let de: serde::de::value::StrDeserializer<'_, serde::de::value::Error> =
            name.into_deserializer();
        ClockPreset::deserialize(de).ok()
    }

    /// The clock model, or a message saying why there is none.
    pub fn model(&self) -> Result<ClockModel, String> {
        match self {
            Self::Preset(name) => Self::preset_from_name(name)
                .map(ClockPreset::model)
                .ok_or_else(|| {
                    format!(
                        "unknown preset \"{name}\" (expected one of {})",
                        CLOCK_PRESET_NAMES.join(", ")
                    )
                }),
            Self::Coefficients(c) => ClockModel::new(c.h0, c.h_minus2).map_err(|e| e.to_string()),
        }
    }
}

/// One base-station site: a tower whose sectors share a position and an oscillator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BtsConfig {
    /// Site identifier, unique in the scenario.
    pub id: String,
    /// `"cdma"` or `"lte"`.
    pub system: System,
    /// Antenna position `[e, n, u]` (m) in the scenario's ENU frame.
    pub position_m: [f64; 3],
    /// Carrier frequency (Hz), `1e6 <= f <= 1e11`.
    pub carrier_hz: f64,
    /// Transmit power of each sector (dBm) towards its boresight, antenna gain included
    /// (EIRP). Default 43 dBm (20 W, assumed: a common macro-cell carrier power).
    #[serde(default = "default_tx_power_dbm")]
    pub tx_power_dbm: f64,
    /// The site oscillator. Default `"ocxo_table2_row1"` (chapter Table 2, row 1, also the
    /// model of the Section 6.4.2 experiment).
    #[serde(default = "default_bts_clock")]
    pub clock: ClockSpec,
    /// Clock bias of sector 0 at `t = 0` (s), `|b| <= 1e-3`. Default: a uniform draw in
    /// +-3 us, the synchronisation to GPS time that cdma2000 recommends (chapter Section 7.1).
    #[serde(default)]
    pub initial_bias_s: Option<f64>,
    /// Fractional frequency offset at `t = 0` (dimensionless), `|y| <= 1e-4`. Default: a draw
    /// from N(0, (1e-9)^2) (assumed: a GPS-steered OCXO holds about 1 ppb).
    #[serde(default)]
    pub initial_drift: Option<f64>,
    /// PN offset (CDMA, 0..=511) of a site without `sectors`.
    #[serde(default)]
    pub pn_offset: Option<u16>,
    /// Physical cell identity (LTE, 0..=503) of a site without `sectors`.
    #[serde(default)]
    pub pci: Option<u16>,
    /// LTE only: allocated bandwidth (MHz), one of chapter Table 4's 1.4, 3, 5, 10, 15, 20.
    /// Default 20.
    #[serde(default)]
    pub lte_bandwidth_mhz: Option<f64>,
    /// LTE only: CRS-aided timing (the DLL sees `W = N_r * 15 kHz`, Table 4) rather than the
    /// SSS alone (`W = 930 kHz`, chapter Section 6.3.1). Default true.
    #[serde(default)]
    pub crs_timing: Option<bool>,
    /// LTE only: number of cell-specific antenna ports, 1, 2 or 4 (TS 36.211 Section 6.10.1).
    /// Descriptive at measurement level. Default 2 (as in chapter Section 6.4.3).
    #[serde(default)]
    pub lte_ports: Option<u8>,
    /// Sectors; sector 0 is the clock reference of Section 7.2. Default: one
    /// omnidirectional sector with the site's `pn_offset` / `pci`.
    #[serde(default)]
    pub sectors: Vec<SectorConfig>,
    /// What the fleet knows of the site position before mapping: `"surveyed"` (default, the
    /// chapter's assumption of Section 4.1), `"none"`, or a coarse database entry
    /// `{ offset_m, bearing_deg, sigma_m }`.
    #[serde(default)]
    pub position_prior: PositionKnowledge,
}

/// What the estimators are told of a site position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PositionKnowledge {
    /// `"surveyed"` or `"none"`.
    Named(KnowledgeName),
    /// A coarse database entry (an OpenCellID / MLS centroid): `offset_m` from the true
    /// position towards `bearing_deg` (clockwise from north), with the database's `range` as
    /// `sigma_m` (per horizontal axis).
    Database(DatabasePrior),
}

impl Default for PositionKnowledge {
    fn default() -> Self {
        Self::Named(KnowledgeName::Surveyed)
    }
}

/// The named kinds of [`PositionKnowledge`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KnowledgeName {
    /// Surveyed: the true position is known.
    Surveyed,
    /// Nothing is known: the mappers must find it.
    None,
}

/// A coarse database position of a site.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatabasePrior {
    /// Distance of the database centroid from the true position (m), `>= 0`.
    pub offset_m: f64,
    /// Direction of that offset (deg clockwise from north), finite.
    pub bearing_deg: f64,
    /// The database's uncertainty (m per horizontal axis), `> 0`.
    pub sigma_m: f64,
}

/// One sector antenna of a site.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectorConfig {
    /// PN offset (CDMA, 0..=511, in units of 64 chips, IS-95).
    #[serde(default)]
    pub pn_offset: Option<u16>,
    /// Physical cell identity (LTE, 0..=503, TS 36.211 Section 6.11).
    #[serde(default)]
    pub pci: Option<u16>,
    /// Boresight azimuth (deg, clockwise from north), finite.
    pub azimuth_deg: f64,
    /// Half-power beamwidth `theta_3dB` (deg), `0 < b <= 360`. Default 65 deg (3GPP TR 36.814
    /// Table A.2.1.1-2).
    #[serde(default = "default_beamwidth_deg")]
    pub beamwidth_deg: f64,
}

/// Largest CDMA PN offset: 512 offsets of 64 chips in the 32 768-chip short code (IS-95).
pub const MAX_PN_OFFSET: u16 = 511;
/// Largest LTE physical cell identity, `3 * 167 + 2` (TS 36.211 Section 6.11).
pub const MAX_PCI: u16 = 503;

/// Chapter Table 4: allocated bandwidth (MHz) and number of used subcarriers `N_r`.
pub const LTE_BANDWIDTHS: [(f64, u32); 6] = [
    (1.4, 72),
    (3.0, 180),
    (5.0, 300),
    (10.0, 600),
    (15.0, 900),
    (20.0, 1200),
];

/// LTE subcarrier spacing `Delta f` (Hz), chapter Section 6.1.1.
pub const LTE_SUBCARRIER_SPACING_HZ: f64 = 15.0e3;

/// `N_r` for an allocated bandwidth of Table 4 (matched to 1e-6 MHz), or `None`.
pub fn lte_subcarriers_used(bandwidth_mhz: f64) -> Option<u32> {
    LTE_BANDWIDTHS
        .iter()
        .find(|(w, _)| (w - bandwidth_mhz).abs() < 1e-6)
        .map(|&(_, n)| n)
}

fn default_tx_power_dbm() -> f64 {
    43.0
}

fn default_bts_clock() -> ClockSpec {
    ClockSpec::Preset("ocxo_table2_row1".to_owned())
}

fn default_beamwidth_deg() -> f64 {
    65.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preset_names_cover_every_preset_in_order() {
        assert_eq!(CLOCK_PRESET_NAMES.len(), ClockPreset::ALL.len());
        for (name, preset) in CLOCK_PRESET_NAMES.iter().zip(ClockPreset::ALL) {
            assert_eq!(ClockSpec::preset_from_name(name), Some(preset), "{name}");
        }
        assert_eq!(ClockSpec::preset_from_name("ocxo9"), None);
        let e = ClockSpec::Preset("ocxo9".into())
            .model()
            .expect_err("unknown");
        assert!(e.starts_with("unknown preset \"ocxo9\" (expected one of ocxo_table2_row1"));
    }

    #[test]
    fn coefficients_are_checked() {
        let ok = ClockSpec::Coefficients(ClockCoefficients {
            h0: 1e-22,
            h_minus2: 1e-26,
        });
        assert_eq!(ok.model().map(|m| m.h0), Ok(1e-22));
        let bad = ClockSpec::Coefficients(ClockCoefficients {
            h0: -1.0,
            h_minus2: 0.0,
        });
        assert!(bad.model().is_err());
    }

    #[test]
    fn table_4_lookup() {
        assert_eq!(lte_subcarriers_used(20.0), Some(1200));
        assert_eq!(lte_subcarriers_used(1.4), Some(72));
        assert_eq!(lte_subcarriers_used(7.0), None);
        assert_eq!(lte_subcarriers_used(f64::NAN), None);
        assert_eq!(System::Lte.to_string(), "lte");
    }
}
