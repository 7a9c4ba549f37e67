//! HTML escaping and number formatting shared by the page and the terminal tables.
//!
//! Every string on the page comes from signed records written by other labs (method names,
//! lab names, orgs, campaigns), so every one goes through `esc`.

use std::fmt::Write;

/// Escapes text for HTML element content and double- or single-quoted attributes.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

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

/// A UTC timestamp "YYYY-MM-DD HH:MM:SS" from Unix milliseconds (civil-from-days).
pub fn utc(ms: u64) -> String {
    let secs = ms / 1000;
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_quotes() {
        assert_eq!(
            esc("<script>alert('x&y')</script>\""),
            "&lt;script&gt;alert(&#39;x&amp;y&#39;)&lt;/script&gt;&quot;"
        );
    }

    #[test]
    fn formats_numbers_intervals_and_times() {
        assert_eq!(num(Some(0.12345), 3), "0.123");
        assert_eq!(num(None, 3), "–");
        assert_eq!(interval(Some(1), Some(3)), "[1, 3]");
        assert_eq!(interval(Some(2), Some(2)), "[2]");
        assert_eq!(utc(1_700_000_000_000), "2023-11-14 22:13:20");
        assert_eq!(utc(0), "1970-01-01 00:00:00");
    }
}
