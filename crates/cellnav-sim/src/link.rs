//! Link budget, ranging noise and Doppler of one transmitter-receiver link.
//!
//! - Carrier-to-noise density (dB-Hz):
//!   `C/N0 = P_tx + G_sector + G_rx - PL(d) - L_excess - S - (N_thermal + NF)`, with
//!   `N_thermal = -174 dBm/Hz` and `S` the shadowing (positive = weaker).
//! - Path loss, log-distance with a free-space reference at `d0 = 1 m`:
//!   `PL(d) = 20 log10(4 pi d0 f / c) + 10 n log10(d / d0)` (Rappaport, *Wireless
//!   Communications*, 2nd ed., eq. 4.69); distances below `d0` are clamped to `d0`.
//! - Sector antenna, 3GPP TR 36.814 Table A.2.1.1-2:
//!   `A(theta) = -min(12 (theta / theta_3dB)^2, A_m)`, `A_m = 20 dB`, `theta` the horizontal
//!   angle off boresight (the vertical pattern is not modelled).
//! - Pseudorange noise standard deviation from the closed-loop DLL variance: chapter eq. (17)
//!   (cdma2000) and eq. (41) (LTE, with the eNodeB's ranging bandwidth).
//! - Doppler: `f_D = -(d/dt range + c (dt_r_dot - dt_s_dot)) / lambda`, `lambda = c / f`.

use cellnav_estimation::ranging::{CdmaDll, LteDll};
use cellnav_geo::SPEED_OF_LIGHT_M_S;
use nalgebra::Vector3;

/// Thermal noise density `k T0` at `T0 = 290 K` (dBm/Hz): `10 log10(1.380649e-23 * 290 /
/// 1e-3) = -173.98`, rounded to the customary -174 (ITU-R P.372).
pub const THERMAL_NOISE_DBM_HZ: f64 = -174.0;

/// Reference distance `d0` of the log-distance model (m).
pub const REFERENCE_DISTANCE_M: f64 = 1.0;

/// Maximum attenuation `A_m` of the sector pattern (dB), TR 36.814 Table A.2.1.1-2.
pub const SECTOR_MAX_ATTENUATION_DB: f64 = 20.0;

/// Free-space loss at `d0` (dB): `20 log10(4 pi d0 f / c)`.
pub fn free_space_reference_loss_db(carrier_hz: f64) -> f64 {
    20.0 * (4.0 * std::f64::consts::PI * REFERENCE_DISTANCE_M * carrier_hz / SPEED_OF_LIGHT_M_S)
        .log10()
}

/// Log-distance path loss (dB) at `distance_m` with exponent `exponent`.
pub fn path_loss_db(distance_m: f64, carrier_hz: f64, exponent: f64) -> f64 {
    let d = distance_m.max(REFERENCE_DISTANCE_M);
    free_space_reference_loss_db(carrier_hz) + 10.0 * exponent * (d / REFERENCE_DISTANCE_M).log10()
}

/// Azimuth of `to` seen from `from` (deg, clockwise from north, in `[0, 360)`); 0 when the
/// points share a horizontal position.
pub fn azimuth_deg(from: &Vector3<f64>, to: &Vector3<f64>) -> f64 {
    let d = to - from;
    if d.x == 0.0 && d.y == 0.0 {
        return 0.0;
    }
    d.x.atan2(d.y).to_degrees().rem_euclid(360.0)
}

/// Sector pattern gain (dB, `<= 0`) towards azimuth `toward_deg` for a sector with boresight
/// `boresight_deg` and half-power beamwidth `beamwidth_deg`.
pub fn sector_gain_db(toward_deg: f64, boresight_deg: f64, beamwidth_deg: f64) -> f64 {
    let off = (toward_deg - boresight_deg + 180.0).rem_euclid(360.0) - 180.0;
    -(12.0 * (off / beamwidth_deg).powi(2)).min(SECTOR_MAX_ATTENUATION_DB)
}

/// The terms of one link budget (all dB or dBm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkBudget {
    /// Transmit EIRP towards boresight (dBm).
    pub tx_power_dbm: f64,
    /// Sector pattern gain towards the receiver (dB).
    pub sector_gain_db: f64,
    /// Receive antenna gain (dBi).
    pub rx_gain_db: f64,
    /// Path loss (dB).
    pub path_loss_db: f64,
    /// Fixed extra loss (dB).
    pub excess_loss_db: f64,
    /// Shadowing (dB, positive attenuates).
    pub shadowing_db: f64,
    /// Receiver noise figure (dB).
    pub noise_figure_db: f64,
}

impl LinkBudget {
    /// Received carrier power (dBm).
    pub fn carrier_dbm(&self) -> f64 {
        self.tx_power_dbm + self.sector_gain_db + self.rx_gain_db
            - self.path_loss_db
            - self.excess_loss_db
            - self.shadowing_db
    }

    /// `C/N0` (dB-Hz).
    pub fn cn0_db_hz(&self) -> f64 {
        self.carrier_dbm() - (THERMAL_NOISE_DBM_HZ + self.noise_figure_db)
    }
}

/// Subaccumulation interval of the LTE SSS C/N0 convention (s): `C T_sub / N0` is the SNR of
/// one SSS correlation (`cellnav_lte::pseudorange`).
pub const LTE_SSS_T_SUB_S: f64 = 10e-3;

/// Subcarriers of one SSS correlation (TS 36.211 §6.11.2.2).
pub const LTE_SSS_SUBCARRIERS: f64 = 62.0;

/// The C/N0 (dB-Hz) of an LTE link at `cn0_db_hz` (against thermal noise) once the co-channel
/// eNodeBs at `others_db_hz` (their own links' C/N0 at the same receiver) are counted as
/// noise: `gamma / (1 + (T_sub / 62) sum gamma_j)`
/// ([`crate::scenario::PropagationConfig::lte_co_channel_interference`]). Non-finite
/// interferers are left out.
pub fn co_channel_cn0_db_hz(cn0_db_hz: f64, others_db_hz: impl IntoIterator<Item = f64>) -> f64 {
    let per_re: f64 = others_db_hz
        .into_iter()
        .filter(|c| c.is_finite())
        .map(|c| 10f64.powf(c / 10.0) * LTE_SSS_T_SUB_S / LTE_SSS_SUBCARRIERS)
        .sum();
    cn0_db_hz - 10.0 * (1.0 + per_re).log10()
}

/// The code tracking loop of a link, which sets its pseudorange noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RangingModel {
    /// cdma2000 pilot DLL, chapter eq. (17).
    Cdma(CdmaDll),
    /// LTE dot-product DLL, chapter eq. (41).
    Lte(LteDll),
}

impl RangingModel {
    /// Pseudorange noise standard deviation (m) at `cn0_db_hz`, or `None` if the model
    /// rejects the input (non-finite C/N0, an unstable loop).
    pub fn sigma_m(&self, cn0_db_hz: f64) -> Option<f64> {
        let var = match self {
            Self::Cdma(d) => d.pseudorange_variance_m2(cn0_db_hz),
            Self::Lte(d) => d.pseudorange_variance_m2(cn0_db_hz),
        }
        .ok()?;
        let s = var.sqrt();
        (s.is_finite() && s >= 0.0).then_some(s)
    }
}

/// Range (m) and range rate (m/s) from a static transmitter at `tx_m` to a receiver at
/// `rx_m` moving with `rx_vel_mps`. The range rate is 0 at zero range.
pub fn range_and_rate(
    rx_m: &Vector3<f64>,
    rx_vel_mps: &Vector3<f64>,
    tx_m: &Vector3<f64>,
) -> (f64, f64) {
    let los = rx_m - tx_m;
    let range = los.norm();
    let rate = if range > 0.0 {
        los.dot(rx_vel_mps) / range
    } else {
        0.0
    };
    (range, rate)
}

/// Doppler (Hz) of a carrier `carrier_hz` for range rate `range_rate_mps` and clock drifts
/// `c dt_r_dot` (receiver) and `c dt_s_dot` (transmitter), in m/s.
pub fn doppler_hz(
    range_rate_mps: f64,
    rx_drift_mps: f64,
    tx_drift_mps: f64,
    carrier_hz: f64,
) -> f64 {
    let wavelength_m = SPEED_OF_LIGHT_M_S / carrier_hz;
    -(range_rate_mps + rx_drift_mps - tx_drift_mps) / wavelength_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{PropagationConfig, ReceiverConfig};

    fn default_cn0(distance_m: f64, carrier_hz: f64) -> f64 {
        let p = PropagationConfig::default();
        LinkBudget {
            tx_power_dbm: 43.0,
            sector_gain_db: 0.0,
            rx_gain_db: 0.0,
            path_loss_db: path_loss_db(distance_m, carrier_hz, p.exponent),
            excess_loss_db: p.excess_loss_db,
            shadowing_db: 0.0,
            noise_figure_db: ReceiverConfig::default().noise_figure_db,
        }
        .cn0_db_hz()
    }

    #[test]
    fn free_space_reference_at_882_mhz() {
        // 4 pi f / c = 37.0025 at 882.75 MHz: 31.364 dB.
        assert!((free_space_reference_loss_db(882.75e6) - 31.364).abs() < 1e-3);
        assert_eq!(
            path_loss_db(0.0, 882.75e6, 3.0),
            free_space_reference_loss_db(882.75e6)
        );
    }

    #[test]
    fn cn0_falls_10n_db_per_decade() {
        for n in [2.0, 2.2, 3.5] {
            let a = path_loss_db(300.0, 1955e6, n);
            let b = path_loss_db(3000.0, 1955e6, n);
            assert!((b - a - 10.0 * n).abs() < 1e-9, "n = {n}");
        }
        let d = default_cn0(100.0, 882.75e6) - default_cn0(1000.0, 882.75e6);
        assert!((d - 22.0).abs() < 1e-9, "{d}");
    }

    /// Defaults: 43 dBm at 882.75 MHz lands in 40-80 dB-Hz from 100 m to 5 km, and in the
    /// chapter's 50-68 dB-Hz (Section 6.4.2) at 0.5-2 km.
    #[test]
    fn default_budget_is_plausible() {
        for d in [100.0, 300.0, 1000.0, 2000.0, 5000.0] {
            let c = default_cn0(d, 882.75e6);
            assert!((40.0..=80.0).contains(&c), "{d} m: {c} dB-Hz");
        }
        for d in [500.0, 1000.0, 2000.0] {
            let c = default_cn0(d, 882.75e6);
            assert!((50.0..=68.0).contains(&c), "{d} m: {c} dB-Hz");
        }
    }

    #[test]
    fn sector_pattern_follows_tr_36_814() {
        assert_eq!(sector_gain_db(120.0, 120.0, 65.0), 0.0);
        assert!((sector_gain_db(152.5, 120.0, 65.0) + 3.0).abs() < 1e-12);
        assert!((sector_gain_db(87.5, 120.0, 65.0) + 3.0).abs() < 1e-12);
        assert_eq!(sector_gain_db(300.0, 120.0, 65.0), -20.0);
        // Wrap-around: 350 deg is 20 deg off a boresight at 10 deg.
        assert!(
            (sector_gain_db(350.0, 10.0, 65.0) + 12.0 * (20.0f64 / 65.0).powi(2)).abs() < 1e-12
        );
        let o = Vector3::zeros();
        assert!((azimuth_deg(&o, &Vector3::new(0.0, 10.0, 0.0))).abs() < 1e-12);
        assert!((azimuth_deg(&o, &Vector3::new(10.0, 0.0, 5.0)) - 90.0).abs() < 1e-12);
        assert!((azimuth_deg(&o, &Vector3::new(-1.0, 0.0, 0.0)) - 270.0).abs() < 1e-12);
        assert_eq!(azimuth_deg(&o, &Vector3::new(0.0, 0.0, 7.0)), 0.0);
    }

    #[test]
    fn ranging_sigma_shrinks_with_cn0_and_bandwidth() {
        let cdma = RangingModel::Cdma(CdmaDll::default());
        let (a, b) = (
            cdma.sigma_m(45.0).expect("ok"),
            cdma.sigma_m(65.0).expect("ok"),
        );
        assert!((a / b - 10.0).abs() < 1e-9, "sigma scales as (C/N0)^-1/2");
        let sss = RangingModel::Lte(LteDll::default());
        let crs = RangingModel::Lte(LteDll {
            bandwidth_hz: 1200.0 * 15e3,
            ..LteDll::default()
        });
        let ratio = sss.sigma_m(60.0).expect("ok") / crs.sigma_m(60.0).expect("ok");
        assert!((ratio - 18e6 / 930e3).abs() < 1e-6, "{ratio}");
        assert_eq!(cdma.sigma_m(f64::NAN), None);
    }

    #[test]
    fn co_channel_interference_lowers_cn0_by_the_interferers_resource_element_energy() {
        assert_eq!(co_channel_cn0_db_hz(55.0, []), 55.0);
        assert_eq!(co_channel_cn0_db_hz(55.0, [f64::NAN]), 55.0);
        // An interferer at 62 / T_sub = 6200 (37.92 dB-Hz) puts one thermal-noise unit in every
        // resource element: 3.01 dB.
        let unit = 10.0 * (LTE_SSS_SUBCARRIERS / LTE_SSS_T_SUB_S).log10();
        assert!((co_channel_cn0_db_hz(55.0, [unit]) - (55.0 - 10.0 * 2f64.log10())).abs() < 1e-9);
        // A 60 dB-Hz interferer: 1 + 1e6 / 6200 = 162.3, 22.1 dB.
        let d = 60.0 - co_channel_cn0_db_hz(60.0, [60.0]);
        assert!(
            (d - 10.0 * (1.0 + 1e6 / 6200.0f64).log10()).abs() < 1e-9,
            "{d}"
        );
        // Interferers add in power.
        let two = co_channel_cn0_db_hz(50.0, [45.0, 45.0]);
        let one = co_channel_cn0_db_hz(50.0, [45.0 + 10.0 * 2f64.log10()]);
        assert!((two - one).abs() < 1e-9);
    }

    #[test]
    fn doppler_sign_and_clock_terms() {
        // Receding at 10 m/s from a 1 GHz carrier: about -33.36 Hz.
        let f = 1.0e9;
        let lambda = SPEED_OF_LIGHT_M_S / f;
        assert!((doppler_hz(10.0, 0.0, 0.0, f) + 10.0 / lambda).abs() < 1e-9);
        // Equal drifts cancel; a drift difference enters exactly like a range rate.
        assert_eq!(doppler_hz(0.0, 3.0, 3.0, f), 0.0);
        assert!((doppler_hz(0.0, 1.0, 0.0, f) - doppler_hz(1.0, 0.0, 0.0, f)).abs() < 1e-12);
        let (r, rr) = range_and_rate(
            &Vector3::new(3.0, 4.0, 0.0),
            &Vector3::new(3.0, 4.0, 0.0),
            &Vector3::zeros(),
        );
        assert_eq!((r, rr), (5.0, 5.0));
        assert_eq!(
            range_and_rate(&Vector3::zeros(), &Vector3::x(), &Vector3::zeros()),
            (0.0, 0.0)
        );
    }
}
