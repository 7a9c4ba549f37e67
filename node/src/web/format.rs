//! Number, interval and time formatting shared by the page and the terminal tables (HTML
//! escaping is maud's, in `html`).

use std::fmt::Write;

/// A float with `digits` decimals, or "–" when absent.
pub fn num(x: Option<f64>, digits: usize) -> String {
    match x {
        Some(v) => {
            let mut s = String::new();
            let _ = write!(s, "{v:.digits$}");
            s
        }
        None => "–".to_string(),
    }
}

/// "[lo, hi]" of a rank interval, or "–".
pub fn interval(lo: Option<u32>, hi: Option<u32>) -> String {
    match (lo, hi) {
        (Some(l), Some(h)) if l == h => format!("[{l}]"),
        (Some(l), Some(h)) => format!("[{l}, {h}]"),
        _ => "–".to_string(),
    }
}

/// A UTC timestamp "YYYY-MM-DD HH:MM:SS" from Unix milliseconds; a time no calendar can
/// show (beyond year 9999) is shown as its milliseconds.
pub fn utc(ms: u64) -> String {
    i64::try_from(ms)
        .ok()
        .and_then(|ms| jiff::Timestamp::from_millisecond(ms).ok())
        .map_or_else(
            || format!("{ms} ms after 1970"),
            |t| t.strftime("%Y-%m-%d %H:%M:%S").to_string(),
        )
}

/// Seconds as "42 s", "7 min" or "2 h 05 min".
pub fn duration_s(s: u64) -> String {
    match s {
        0..=99 => format!("{s} s"),
        100..=5999 => format!("{} min", s.div_ceil(60)),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_numbers_intervals_and_times() {
        assert_eq!(num(Some(0.12345), 3), "0.123");
        assert_eq!(num(None, 3), "–");
        assert_eq!(interval(Some(1), Some(3)), "[1, 3]");
        assert_eq!(interval(Some(2), Some(2)), "[2]");
        assert_eq!(utc(1_700_000_000_000), "2023-11-14 22:13:20");
        assert_eq!(utc(0), "1970-01-01 00:00:00");
        // 2024-02-29T23:59:59.999Z (a leap day; milliseconds are cut, not rounded).
        assert_eq!(utc(1_709_251_199_999), "2024-02-29 23:59:59");
        assert_eq!(utc(u64::MAX), "18446744073709551615 ms after 1970");
    }

    #[test]
    fn durations_read_in_the_unit_that_fits() {
        assert_eq!(super::duration_s(42), "42 s");
        assert_eq!(super::duration_s(420), "7 min");
        assert_eq!(super::duration_s(7500), "2 h 05 min");
    }
}
