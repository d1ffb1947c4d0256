//! Times as the store keeps them: UTC text `YYYY-MM-DDTHH:MM:SSZ`, which sorts as it reads, and its
//! first ten characters are the date.

use std::time::{SystemTime, UNIX_EPOCH};

use crate::StoreError;

/// Days from 1970-01-01 to the civil date (proleptic Gregorian; H. Hinnant's `days_from_civil`).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * (m + if m > 2 { -3 } else { 9 }) + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The civil date of a day count from 1970-01-01 (`civil_from_days`).
fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// Seconds since 1970-01-01T00:00:00Z as the store's text.
#[must_use]
pub fn format_unix(secs: i64) -> String {
    let (days, s) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        s / 3600,
        s % 3600 / 60,
        s % 60
    )
}

/// A system time as the store's text (to the second).
#[must_use]
pub fn format_system_time(t: SystemTime) -> String {
    let secs = match t.duration_since(UNIX_EPOCH) {
        Ok(d) => i64::try_from(d.as_secs()).unwrap_or(i64::MAX),
        Err(e) => -i64::try_from(e.duration().as_secs()).unwrap_or(i64::MAX),
    };
    format_unix(secs)
}

/// Now, as the store's text.
#[must_use]
pub fn now() -> String {
    format_system_time(SystemTime::now())
}

/// Parses `YYYY-MM-DD` (midnight UTC) or `YYYY-MM-DDTHH:MM:SS` with an optional `Z` (a space may stand
/// for the `T`) into the store's text.
///
/// # Errors
/// Anything else, or a field out of range (month 13, 31 February, hour 24).
pub fn parse_time(text: &str) -> Result<String, StoreError> {
    parse_unix(text).map(format_unix)
}

/// Seconds since 1970-01-01 UTC of a time [`parse_time`] reads; `None` for text it refuses.
#[must_use]
pub fn unix_seconds(text: &str) -> Option<i64> {
    parse_unix(text).ok()
}

fn parse_unix(text: &str) -> Result<i64, StoreError> {
    let bad = || StoreError::BadTime {
        value: text.to_owned(),
    };
    let t = text.trim();
    let t = t.strip_suffix('Z').unwrap_or(t);
    let (date, clock) = match t.split_once(['T', ' ']) {
        Some((d, c)) => (d, Some(c)),
        None => (t, None),
    };
    let num = |s: &str, len: usize| -> Result<i64, StoreError> {
        if s.len() == len && s.bytes().all(|b| b.is_ascii_digit()) {
            s.parse().map_err(|_| bad())
        } else {
            Err(bad())
        }
    };
    let parts: Vec<&str> = date.split('-').collect();
    let [y, m, d] = parts[..] else {
        return Err(bad());
    };
    let (y, m, d) = (num(y, 4)?, num(m, 2)?, num(d, 2)?);
    if !(1..=12).contains(&m) || d < 1 || civil_from_days(days_from_civil(y, m, d)) != (y, m, d) {
        return Err(bad());
    }
    let (hh, mm, ss) = match clock {
        None => (0, 0, 0),
        Some(c) => {
            let parts: Vec<&str> = c.split(':').collect();
            let [h, mi, s] = parts[..] else {
                return Err(bad());
            };
            (num(h, 2)?, num(mi, 2)?, num(s, 2)?)
        }
    };
    if hh > 23 || mm > 59 || ss > 59 {
        return Err(bad());
    }
    Ok(days_from_civil(y, m, d) * 86_400 + hh * 3600 + mm * 60 + ss)
}

/// The date part (`YYYY-MM-DD`) of a store time.
#[must_use]
pub fn date_of(time: &str) -> &str {
    time.get(..10).unwrap_or(time)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn known_instants_format_as_utc() {
        assert_eq!(format_unix(0), "1970-01-01T00:00:00Z");
        // `date -u -d @1700000000` gives Tue Nov 14 22:13:20 UTC 2023.
        assert_eq!(format_unix(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(format_unix(951_782_400), "2000-02-29T00:00:00Z");
    }

    #[test]
    fn dates_and_times_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_time("2026-05-04").unwrap(), "2026-05-04T00:00:00Z");
        assert_eq!(
            parse_time("2026-05-04T07:08:09Z").unwrap(),
            "2026-05-04T07:08:09Z"
        );
        assert_eq!(parse_time("2026-05-04 07:08:09").unwrap(), "2026-05-04T07:08:09Z");
        for bad in [
            "2026-02-30",
            "2026-13-01",
            "26-05-04",
            "2026-05-04T24:00:00",
            "yesterday",
            "",
        ] {
            assert!(parse_time(bad).is_err(), "{bad}");
        }
        assert_eq!(date_of("2026-05-04T07:08:09Z"), "2026-05-04");
    }
}
