//! The trials CSV that `rb2 rank local` reads: a header naming at least
//! `lab,task,method,split,metric` (optionally `campaign`; any other columns are ignored, so
//! the table `rb2 export trials --format csv` writes reads as it is), one trial per line,
//! RFC 4180 quoting. The file is the researcher's: every error names the line and the
//! column, so they can fix it.

#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::collections::BTreeMap;

/// Campaign of rows without a `campaign` column or with an empty one.
pub const DEFAULT_CAMPAIGN: &str = "default";

/// The test-split metrics, grouped by (lab, task, campaign) and then by method (sorted maps,
/// so the output order never depends on the row order).
pub type Trials = BTreeMap<(String, String, String), BTreeMap<String, Vec<f64>>>;

/// What is wrong with a trials CSV, with the line (1-based, the header is line 1) and column.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrialsCsvError {
    #[error("the file is empty (want a header line lab,task,method,split,metric)")]
    Empty,
    #[error("line 1, column {column} ({name:?}): duplicate column name")]
    DuplicateColumn { column: usize, name: String },
    #[error(
        "line 1: the header has no `{want}` column (need lab,task,method,split,metric; found {found})"
    )]
    MissingColumn { want: &'static str, found: String },
    #[error("line {line}: expected {expected} fields (as in the header), found {found}{hint}")]
    FieldCount {
        line: u64,
        expected: usize,
        found: usize,
        hint: &'static str,
    },
    #[error("line {line}, column {column} ({name}): empty")]
    EmptyField {
        line: u64,
        column: usize,
        name: &'static str,
    },
    #[error("line {line}, column {column} (metric): {raw:?} is not a finite number")]
    Metric {
        line: u64,
        column: usize,
        raw: String,
    },
    #[error("{0}")]
    Csv(String),
    #[error("no rows with split = test")]
    NoTestRows,
}

struct Columns {
    lab: usize,
    task: usize,
    method: usize,
    split: usize,
    metric: usize,
    campaign: Option<usize>,
    count: usize,
}

fn header(record: &csv::StringRecord) -> Result<Columns, TrialsCsvError> {
    let names: Vec<String> = record
        .iter()
        .map(|s| s.trim().to_ascii_lowercase())
        .collect();
    for (i, n) in names.iter().enumerate() {
        if !n.is_empty() && names.iter().take(i).any(|m| m == n) {
            return Err(TrialsCsvError::DuplicateColumn {
                column: i + 1,
                name: n.clone(),
            });
        }
    }
    let find = |want: &str| names.iter().position(|n| n == want);
    let need = |want: &'static str| {
        find(want).ok_or_else(|| TrialsCsvError::MissingColumn {
            want,
            found: names.join(","),
        })
    };
    Ok(Columns {
        lab: need("lab")?,
        task: need("task")?,
        method: need("method")?,
        split: need("split")?,
        metric: need("metric")?,
        campaign: find("campaign"),
        count: names.len(),
    })
}

/// Parse the CSV text (RFC 4180, through the `csv` crate: a quoted field may hold commas,
/// quotes and newlines); only rows whose `split` is `test` (any case) are kept.
pub fn parse(text: &str) -> Result<Trials, TrialsCsvError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut rows = reader.records();
    let cols = match rows.next() {
        Some(r) => header(&r.map_err(|e| TrialsCsvError::Csv(csv_error(&e)))?)?,
        None => return Err(TrialsCsvError::Empty),
    };
    let mut trials = Trials::new();
    for row in rows {
        let row = row.map_err(|e| TrialsCsvError::Csv(csv_error(&e)))?;
        let line = row.position().map_or(0, csv::Position::line);
        if row.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        if row.len() != cols.count {
            let hint = if row.iter().any(|f| f.contains('\n')) {
                " (an unterminated quoted field?)"
            } else {
                ""
            };
            return Err(TrialsCsvError::FieldCount {
                line,
                expected: cols.count,
                found: row.len(),
                hint,
            });
        }
        let field = |i: usize| row.get(i).unwrap_or("").trim();
        let get = |i: usize, name: &'static str| {
            let v = field(i);
            if v.is_empty() {
                return Err(TrialsCsvError::EmptyField {
                    line,
                    column: i + 1,
                    name,
                });
            }
            Ok(v.to_string())
        };
        if !field(cols.split).eq_ignore_ascii_case("test") {
            continue;
        }
        let raw = field(cols.metric);
        let metric = raw
            .parse::<f64>()
            .ok()
            .filter(|m| m.is_finite())
            .ok_or_else(|| TrialsCsvError::Metric {
                line,
                column: cols.metric + 1,
                raw: raw.to_string(),
            })?;
        let campaign = cols
            .campaign
            .map(|c| field(c).to_string())
            .filter(|c| !c.is_empty())
            .unwrap_or_else(|| DEFAULT_CAMPAIGN.to_string());
        let key = (get(cols.lab, "lab")?, get(cols.task, "task")?, campaign);
        trials
            .entry(key)
            .or_default()
            .entry(get(cols.method, "method")?)
            .or_default()
            .push(metric);
    }
    if trials.is_empty() {
        return Err(TrialsCsvError::NoTestRows);
    }
    Ok(trials)
}

/// A CSV reader error as a sentence that names the line.
fn csv_error(e: &csv::Error) -> String {
    match e.position() {
        Some(p) => format!("line {}: {}", p.line(), e),
        None => e.to_string(),
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn quoting_and_grouping() {
        let csv = "\u{feff}Lab,task,method,split,metric,note\n\
                   l1,pour,\"BC, Open\",test,0.5,\"a \"\"q\"\"\"\n\
                   l1,pour,NDP,train,0.9,\n\
                   \n\
                   l1,pour,NDP,TEST,0.25,x\r\n";
        let t = parse(csv).unwrap();
        let m = &t[&("l1".into(), "pour".into(), "default".into())];
        assert_eq!(m["BC, Open"], [0.5]);
        assert_eq!(m["NDP"], [0.25]);
    }

    #[test]
    fn a_quoted_field_may_hold_a_newline() {
        let csv = "lab,task,method,split,metric\n\
                   l1,pour,\"BC\nOpen\",test,0.5\n\
                   l1,pour,NDP,test,0.25\n";
        let t = parse(csv).unwrap();
        let m = &t[&("l1".into(), "pour".into(), "default".into())];
        assert_eq!(m["BC\nOpen"], [0.5]);
        assert_eq!(m["NDP"], [0.25]);
    }

    #[test]
    fn errors_name_line_and_column() {
        let bad = "lab,task,method,split,metric\nl,t,m,test,0.1\nl,t,m,test,abc\n";
        let e = format!("{:#}", parse(bad).unwrap_err());
        assert!(e.contains("line 3, column 5 (metric)"), "{e}");
        let e = format!("{:#}", parse("lab,task,method,split\n").unwrap_err());
        assert!(e.contains("no `metric` column"), "{e}");
        let e = format!(
            "{:#}",
            parse("lab,task,method,split,metric\nl,t,m,test\n").unwrap_err()
        );
        assert!(e.contains("line 2: expected 5 fields"), "{e}");
        let e = format!(
            "{:#}",
            parse("lab,task,method,split,metric\nl,,m,test,1\n").unwrap_err()
        );
        assert!(e.contains("line 2, column 2 (task): empty"), "{e}");
        let e = format!(
            "{:#}",
            parse("lab,task,method,split,metric\nl,\"t,m,test,1\n").unwrap_err()
        );
        assert!(e.contains("line 2: expected 5 fields"), "{e}");
        assert!(e.contains("unterminated quoted field"), "{e}");
        let e = format!(
            "{:#}",
            parse("lab,task,method,split,metric\nl,t,m,test,inf\n").unwrap_err()
        );
        assert!(e.contains("not a finite number"), "{e}");
        assert!(parse("lab,task,method,split,metric\nl,t,m,train,1\n").is_err());
        assert!(parse("").is_err());
    }
}
