//! GPS time as integer nanoseconds ([`GpsTime`]), GPS week / time of week, and conversion to
//! and from UTC calendar dates with the leap-second table.
//!
//! GPS time is a continuous atomic scale with no leap seconds whose zero is 1980-01-06
//! 00:00:00 UTC (IS-GPS-200, Section 3.3.4); weeks are counted from that instant without
//! roll-over and the time of week (TOW) runs from Sunday 00:00:00 GPS (IS-GPS-200,
//! Section 20.3.3.5.2.4: 604 800 s per week).

mod calendar;
mod iso8601;
mod leap_seconds;

pub use calendar::UtcDateTime;
pub use leap_seconds::{LEAP_SECONDS, gps_minus_utc_s};

use crate::GeoError;
use crate::wgs84::finite;
use leap_seconds::{gps_minus_utc_on_utc_day, is_in_leap_second, is_table_leap_second};

/// Nanoseconds per second.
pub const NANOS_PER_SECOND: i64 = 1_000_000_000;
/// Seconds per GPS week (IS-GPS-200, Section 20.3.3.5.2.4).
pub const SECONDS_PER_WEEK: i64 = 604_800;
/// Nanoseconds per GPS week.
pub const NANOS_PER_WEEK: i64 = SECONDS_PER_WEEK * NANOS_PER_SECOND;
/// Seconds per (non-leap-second) day.
pub const SECONDS_PER_DAY: i64 = 86_400;

/// An instant on the GPS time scale: nanoseconds since the GPS epoch 1980-01-06T00:00:00
/// (GPS time, no leap seconds). Negative values are instants before the epoch.
///
/// The `i64` covers about 1687 to 2272. Arithmetic with `+`/`-` saturates at the ends of that
/// range instead of overflowing, so it never panics; use [`GpsTime::checked_add_ns`] and
/// friends to detect overflow.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(transparent)]
pub struct GpsTime(pub i64);

impl GpsTime {
    /// The GPS epoch, 1980-01-06T00:00:00 GPS (= UTC).
    pub const EPOCH: GpsTime = GpsTime(0);

    /// The instant `tow_ns` nanoseconds into GPS week `week` (weeks counted from the epoch,
    /// without the 10-bit roll-over of the broadcast week number).
    ///
    /// # Errors
    ///
    /// `tow_ns` outside `[0, NANOS_PER_WEEK)`, or a week too large for the `i64` scale.
    pub fn from_week_tow(week: u32, tow_ns: i64) -> Result<GpsTime, GeoError> {
        if !(0..NANOS_PER_WEEK).contains(&tow_ns) {
            return Err(GeoError::IntegerOutOfRange {
                field: "tow_ns",
                value: tow_ns,
                min: 0,
                max: NANOS_PER_WEEK - 1,
            });
        }
        i64::from(week)
            .checked_mul(NANOS_PER_WEEK)
            .and_then(|w| w.checked_add(tow_ns))
            .map(GpsTime)
            .ok_or(GeoError::IntegerOutOfRange {
                field: "week",
                value: i64::from(week),
                min: 0,
                max: (i64::MAX - tow_ns) / NANOS_PER_WEEK,
            })
    }

    /// As [`GpsTime::from_week_tow`] with the time of week in (fractional) seconds, as RINEX
    /// navigation files give `toe`; rounded to the nearest nanosecond.
    ///
    /// # Errors
    ///
    /// Non-finite `tow_s`, `tow_s` outside `[0, 604800)`, or a week too large.
    pub fn from_week_tow_s(week: u32, tow_s: f64) -> Result<GpsTime, GeoError> {
        finite("tow_s", tow_s)?;
        let max_s = SECONDS_PER_WEEK as f64;
        if !(0.0..max_s).contains(&tow_s) {
            return Err(GeoError::OutOfRange {
                field: "tow_s",
                value: tow_s,
                min: 0.0,
                max: max_s,
            });
        }
        let tow_ns = GpsTime::from_seconds_f64(tow_s)?.0.min(NANOS_PER_WEEK - 1);
        GpsTime::from_week_tow(week, tow_ns)
    }

    /// GPS week number (floor division: negative before the epoch).
    pub fn week(&self) -> i64 {
        self.0.div_euclid(NANOS_PER_WEEK)
    }

    /// Nanoseconds into the GPS week, in `[0, NANOS_PER_WEEK)` even before the epoch.
    pub fn tow_ns(&self) -> i64 {
        self.0.rem_euclid(NANOS_PER_WEEK)
    }

    /// Seconds into the GPS week, in `[0, 604800)`.
    pub fn tow_s(&self) -> f64 {
        self.tow_ns() as f64 / NANOS_PER_SECOND as f64
    }

    /// The instant `s` seconds after the epoch, rounded to the nearest nanosecond.
    ///
    /// # Errors
    ///
    /// Non-finite `s`, or `s` outside the `i64` nanosecond range (about ±9.22e9 s).
    pub fn from_seconds_f64(s: f64) -> Result<GpsTime, GeoError> {
        finite("seconds", s)?;
        let out_of_range = GeoError::OutOfRange {
            field: "seconds",
            value: s,
            min: i64::MIN as f64 / NANOS_PER_SECOND as f64,
            max: i64::MAX as f64 / NANOS_PER_SECOND as f64,
        };
        let whole_s = s.floor();
        // Whole seconds well inside i64 before the cast; the exact bound is checked below.
        if whole_s.abs() > 1e10 {
            return Err(out_of_range);
        }
        // s - floor(s) is exact; the rounded fraction is in [0, 1e9].
        let frac_ns = ((s - whole_s) * NANOS_PER_SECOND as f64).round() as i64;
        let ns = i128::from(whole_s as i64) * i128::from(NANOS_PER_SECOND) + i128::from(frac_ns);
        i64::try_from(ns).map(GpsTime).map_err(|_| out_of_range)
    }

    /// Seconds since the epoch. Whole seconds and the fraction are converted separately, so
    /// the result is the `f64` nearest the exact value.
    pub fn as_seconds_f64(&self) -> f64 {
        self.0.div_euclid(NANOS_PER_SECOND) as f64
            + self.0.rem_euclid(NANOS_PER_SECOND) as f64 / NANOS_PER_SECOND as f64
    }

    /// `self + ns`, or `None` on overflow.
    pub fn checked_add_ns(self, ns: i64) -> Option<GpsTime> {
        self.0.checked_add(ns).map(GpsTime)
    }

    /// `self - ns`, or `None` on overflow.
    pub fn checked_sub_ns(self, ns: i64) -> Option<GpsTime> {
        self.0.checked_sub(ns).map(GpsTime)
    }

    /// `self - earlier` in nanoseconds, or `None` on overflow.
    pub fn checked_diff_ns(self, earlier: GpsTime) -> Option<i64> {
        self.0.checked_sub(earlier.0)
    }

    /// The GPS instant of a UTC date and time, applying the leap-second table.
    ///
    /// `second = 60` is accepted exactly at the positive leap seconds of the table
    /// (23:59:60 on the day before each entry).
    ///
    /// # Errors
    ///
    /// An invalid field ([`UtcDateTime::validate`]), `second = 60` at an instant that is not a
    /// leap second ([`GeoError::NotALeapSecond`]), or a date outside the `i64` range.
    pub fn from_utc(utc: &UtcDateTime) -> Result<GpsTime, GeoError> {
        utc.validate()?;
        if utc.second == 60 && !is_table_leap_second(utc) {
            return Err(GeoError::NotALeapSecond {
                year: utc.year,
                month: utc.month,
                day: utc.day,
                hour: utc.hour,
                minute: utc.minute,
            });
        }
        let (day, secs) = utc.day_and_second();
        // 23:59:60 naturally counts as 86 400 s into the day: one second after 23:59:59, with
        // the day's offset still in force.
        seconds_to_gps(
            day * SECONDS_PER_DAY + secs + gps_minus_utc_on_utc_day(day),
            utc,
        )
    }

    /// The UTC date and time of this instant. Inside a positive leap second the result has
    /// `second = 60`. Before the first table entry no leap seconds are applied.
    pub fn to_utc(&self) -> UtcDateTime {
        let offset_ns = gps_minus_utc_s(*self) * NANOS_PER_SECOND;
        if is_in_leap_second(*self) {
            // Render as 23:59:59.x of the day ending with the leap second, then relabel.
            let before = self.0.saturating_sub(offset_ns + NANOS_PER_SECOND);
            let dt = UtcDateTime::from_nanos_since_gps_epoch_date(before);
            UtcDateTime { second: 60, ..dt }
        } else {
            UtcDateTime::from_nanos_since_gps_epoch_date(self.0.saturating_sub(offset_ns))
        }
    }

    /// The GPS instant of a calendar date and time read on the GPS time scale (no leap
    /// seconds applied), as RINEX navigation files give epochs.
    ///
    /// # Errors
    ///
    /// An invalid field, `second = 60` (which never occurs on the GPS scale), or a date
    /// outside the `i64` range.
    pub fn from_gps_civil(dt: &UtcDateTime) -> Result<GpsTime, GeoError> {
        dt.validate()?;
        if dt.second == 60 {
            return Err(GeoError::IntegerOutOfRange {
                field: "second",
                value: 60,
                min: 0,
                max: 59,
            });
        }
        let (day, secs) = dt.day_and_second();
        seconds_to_gps(day * SECONDS_PER_DAY + secs, dt)
    }

    /// The calendar date and time of this instant read on the GPS time scale (no leap
    /// seconds); the inverse of [`GpsTime::from_gps_civil`].
    pub fn to_gps_civil(&self) -> UtcDateTime {
        UtcDateTime::from_nanos_since_gps_epoch_date(self.0)
    }
}

/// Whole seconds since the epoch plus `dt.nanosecond`, checked against the `i64` range
/// (computed in `i128`; days from an `i32` year are below 1e12, so `day * 86400 + secs` cannot
/// overflow `i64`).
fn seconds_to_gps(seconds: i64, dt: &UtcDateTime) -> Result<GpsTime, GeoError> {
    let ns = i128::from(seconds) * i128::from(NANOS_PER_SECOND) + i128::from(dt.nanosecond);
    i64::try_from(ns)
        .map(GpsTime)
        .map_err(|_| GeoError::IntegerOutOfRange {
            field: "year",
            value: i64::from(dt.year),
            min: 1688,
            max: 2271,
        })
}

impl std::ops::Add<i64> for GpsTime {
    type Output = GpsTime;
    /// Adds nanoseconds, saturating at the ends of the `i64` range (never panics).
    fn add(self, ns: i64) -> GpsTime {
        GpsTime(self.0.saturating_add(ns))
    }
}

impl std::ops::Sub<i64> for GpsTime {
    type Output = GpsTime;
    /// Subtracts nanoseconds, saturating at the ends of the `i64` range (never panics).
    fn sub(self, ns: i64) -> GpsTime {
        GpsTime(self.0.saturating_sub(ns))
    }
}

impl std::ops::Sub<GpsTime> for GpsTime {
    type Output = i64;
    /// The difference in nanoseconds, saturating at the ends of the `i64` range (never panics).
    fn sub(self, earlier: GpsTime) -> i64 {
        self.0.saturating_sub(earlier.0)
    }
}

impl std::ops::AddAssign<i64> for GpsTime {
    fn add_assign(&mut self, ns: i64) {
        *self = *self + ns;
    }
}

impl std::ops::SubAssign<i64> for GpsTime {
    fn sub_assign(&mut self, ns: i64) {
        *self = *self - ns;
    }
}

impl std::fmt::Display for GpsTime {
    /// `week W tow S.sssssssss`, e.g. `week 1865 tow 266368.000000000`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let tow_ns = self.tow_ns();
        write!(
            f,
            "week {} tow {}.{:09}",
            self.week(),
            tow_ns / NANOS_PER_SECOND,
            tow_ns % NANOS_PER_SECOND
        )
    }
}

#[cfg(test)]
mod tests;
