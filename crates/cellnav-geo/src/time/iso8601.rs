//! ISO 8601 text to [`GpsTime`]: one parser for scenario files, SigMF `core:datetime` and the
//! command line.

use super::{GpsTime, UtcDateTime};
use crate::GeoError;

impl GpsTime {
    /// Parses an ISO 8601 UTC instant, `YYYY-MM-DDTHH:MM:SS[.fraction](Z|+HH:MM|-HH:MM)` (the
    /// SigMF `core:datetime` form, scenario files' `start_utc`), to GPS time: the fraction
    /// has up to 9 digits, the date and time may be separated by `T`, `t` or a space, and an
    /// offset from UTC is removed. Errors name the text and the part that was wrong.
    pub fn parse_utc(text: &str) -> Result<GpsTime, GeoError> {
        let bad = |reason: &str| GeoError::BadUtcText {
            text: text.to_owned(),
            reason: reason.to_owned(),
        };
        let digits = |s: &str, what: &str| -> Result<i64, GeoError> {
            if s.is_empty() || s.len() > 9 || !s.bytes().all(|b| b.is_ascii_digit()) {
                return Err(bad(&format!("{what} {s:?} is not a number")));
            }
            s.parse()
                .map_err(|_| bad(&format!("{what} {s:?} is out of range")))
        };
        let narrow = |v: i64, what: &str| -> Result<u8, GeoError> {
            u8::try_from(v).map_err(|_| bad(&format!("{what} {v} is out of range")))
        };
        let t = text.trim();
        let (date, rest) = t
            .split_once(['T', 't', ' '])
            .ok_or_else(|| bad("no 'T' between date and time"))?;
        let (clock, offset_s) = if let Some(c) = rest.strip_suffix(['Z', 'z']) {
            (c, 0i64)
        } else if let Some(i) = rest.rfind(['+', '-']) {
            let (c, off) = rest.split_at(i);
            let sign = if off.starts_with('-') { -1 } else { 1 };
            let (h, m) = off[1..]
                .split_once(':')
                .ok_or_else(|| bad("offset not +HH:MM"))?;
            let (h, m) = (digits(h, "offset hours")?, digits(m, "offset minutes")?);
            if h > 23 || m > 59 {
                return Err(bad("offset out of range"));
            }
            (c, sign * (h * 3600 + m * 60))
        } else {
            return Err(bad("no time zone"));
        };
        let d: Vec<&str> = date.split('-').collect();
        let [y, mo, da] = d.as_slice() else {
            return Err(bad("date not YYYY-MM-DD"));
        };
        if y.len() != 4 || mo.len() != 2 || da.len() != 2 {
            return Err(bad("date not YYYY-MM-DD"));
        }
        let c: Vec<&str> = clock.split(':').collect();
        let [h, mi, sec] = c.as_slice() else {
            return Err(bad("time not HH:MM:SS"));
        };
        let (sec, frac) = sec.split_once('.').unwrap_or((sec, ""));
        if h.len() != 2 || mi.len() != 2 || sec.len() != 2 {
            return Err(bad("time not HH:MM:SS"));
        }
        if clock.contains('.') && frac.is_empty() {
            return Err(bad("empty fraction of a second"));
        }
        let nanos = if frac.is_empty() {
            0
        } else {
            digits(frac, "fraction")? * 10i64.pow(9 - frac.len() as u32)
        };
        let year = i32::try_from(digits(y, "year")?).map_err(|_| bad("year out of range"))?;
        let utc = UtcDateTime::new(
            year,
            narrow(digits(mo, "month")?, "month")?,
            narrow(digits(da, "day")?, "day")?,
            narrow(digits(h, "hour")?, "hour")?,
            narrow(digits(mi, "minute")?, "minute")?,
            narrow(digits(sec, "second")?, "second")?,
            nanos as u32,
        )
        .map_err(|e| bad(&e.to_string()))?;
        GpsTime::from_utc(&utc)
            .map_err(|e| bad(&e.to_string()))?
            .checked_sub_ns(offset_s * 1_000_000_000)
            .ok_or_else(|| bad("out of the GPS time range"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_texts_parse_with_fractions_and_offsets() {
        // 2017-01-01 onwards GPS - UTC = 18 s.
        let t = GpsTime::parse_utc("2024-05-01T12:00:00.25Z").expect("valid");
        assert_eq!(GpsTime::parse_utc("2024-05-01T14:00:00.25+02:00"), Ok(t));
        assert_eq!(GpsTime::parse_utc(" 2024-05-01 09:30:00.25-02:30 "), Ok(t));
        assert_eq!(
            t.to_utc(),
            UtcDateTime::new(2024, 5, 1, 12, 0, 0, 250_000_000).unwrap()
        );
        let whole = GpsTime::parse_utc("2016-09-23T12:34:56Z").unwrap();
        assert_eq!(
            whole.to_utc(),
            UtcDateTime::new(2016, 9, 23, 12, 34, 56, 0).unwrap()
        );
    }

    #[test]
    fn bad_utc_texts_are_named() {
        for bad in [
            "",
            "2024-05-01",
            "2024-05-01T12:00:00",
            "2024-13-01T12:00:00Z",
            "2024-05-01T12:00:0xZ",
            "2024-05-01T12:00:00.Z",
            "2024-5-01T12:00:00Z",
            "20a4-05-01T12:00:00Z",
            "2024-05-01T12:00:00+2:0x",
            "2024-05-01T12:00:00.1234567890Z",
            "2024-02-30T00:00:00Z",
            "2024-05-01T12:00:60Z",
        ] {
            let e = GpsTime::parse_utc(bad).expect_err(bad);
            assert!(matches!(e, GeoError::BadUtcText { .. }), "{bad}: {e:?}");
            assert!(e.to_string().contains(&format!("{bad:?}")), "{e}");
        }
    }
}
