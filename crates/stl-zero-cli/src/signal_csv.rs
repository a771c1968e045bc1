//! Signals from CSV files.

use std::io::Read;

use stl_core::Signal;

use crate::error::CliError;

/// How far a time stamp may stray from the grid of the sampling period, as a share of it.
const CLOCK_TOLERANCE: f64 = 1e-6;

/// Reads a signal from CSV: the header names the components; a column `t` or `time`, if
/// present, is not part of the signal and must read `0, 1, 2, ...` (sample indices) or, with a
/// sampling `period` in seconds, `t0, t0 + period, t0 + 2 period, ...`.
pub fn read_signal_csv(reader: impl Read, period: Option<f64>) -> Result<Signal, CliError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .has_headers(true)
        .from_reader(reader);
    let header = rdr
        .headers()
        .map_err(|e| csv_error(1, e.to_string()))?
        .clone();
    let names: Vec<String> = header.iter().map(str::to_string).collect();
    if names.iter().any(String::is_empty) {
        return Err(csv_error(1, "empty column name in the header".into()));
    }
    let time_col = names.iter().position(|n| n == "t" || n == "time");
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (row, record) in rdr.records().enumerate() {
        let line = row + 2;
        let record = record.map_err(|e| csv_error(line, e.to_string()))?;
        if record.len() != names.len() {
            return Err(csv_error(
                line,
                format!("{} fields, the header has {}", record.len(), names.len()),
            ));
        }
        for (k, field) in record.iter().enumerate() {
            let v: f64 = field.parse().map_err(|_| {
                csv_error(
                    line,
                    format!("`{field}` in column `{}` is not a number", names[k]),
                )
            })?;
            if !v.is_finite() {
                return Err(csv_error(
                    line,
                    format!("`{field}` in column `{}` is not finite", names[k]),
                ));
            }
            if Some(k) == time_col {
                check_clock(
                    &names[k],
                    field,
                    v,
                    row,
                    columns[k].first().copied(),
                    period,
                )
                .map_err(|reason| csv_error(line, reason))?;
            }
            columns[k].push(v);
        }
    }
    if columns.first().is_none_or(Vec::is_empty) {
        return Err(csv_error(1, "no samples".into()));
    }
    let (names, columns): (Vec<String>, Vec<Vec<f64>>) = names
        .into_iter()
        .zip(columns)
        .enumerate()
        .filter(|(k, _)| Some(*k) != time_col)
        .map(|(_, nc)| nc)
        .unzip();
    Ok(Signal::new(names, columns)?)
}

/// Checks the time stamp `v` (text `field`) of sample `row` against the first one `t0`: the
/// index itself without a period, `t0 + row * period` with one.
fn check_clock(
    name: &str,
    field: &str,
    v: f64,
    row: usize,
    t0: Option<f64>,
    period: Option<f64>,
) -> Result<(), String> {
    match period {
        None if v != row as f64 => Err(format!(
            "time column `{name}` reads {field}, expected {row} (sample indices; give --dt for \
             time stamps in seconds)"
        )),
        None => Ok(()),
        Some(dt) => {
            let t0 = t0.unwrap_or(v);
            let expected = t0 + row as f64 * dt;
            if (v - expected).abs() > CLOCK_TOLERANCE * dt {
                Err(format!(
                    "time column `{name}` reads {field}, expected {expected} (a sample every \
                     {dt} s from {t0})"
                ))
            } else {
                Ok(())
            }
        }
    }
}

fn csv_error(line: usize, reason: String) -> CliError {
    CliError::Csv { line, reason }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_columns_and_checks_the_time_column() {
        let s = read_signal_csv("t,x,y\n0,1.0,2.0\n1,1.5,2.5\n".as_bytes(), None).unwrap();
        assert_eq!(s.names(), &["x".to_string(), "y".to_string()]);
        assert_eq!(s.column("x").unwrap(), &[1.0, 1.5]);
        match read_signal_csv("t,x\n0,1\n2,3\n".as_bytes(), None) {
            Err(CliError::Csv { line, reason }) => {
                assert_eq!(line, 3);
                assert!(reason.contains("expected 1"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn time_in_seconds_is_checked_against_the_period() {
        let csv = "t,x\n0.0,1\n0.5,2\n1.0,3\n1.5,4\n";
        let s = read_signal_csv(csv.as_bytes(), Some(0.5)).unwrap();
        assert_eq!(s.column("x").unwrap(), &[1.0, 2.0, 3.0, 4.0]);
        // A log that starts at a time stamp of its own.
        let s = read_signal_csv("time,x\n12.1,1\n12.2,2\n12.3,3\n".as_bytes(), Some(0.1));
        assert_eq!(s.unwrap().len(), 3);
        match read_signal_csv("t,x\n0.0,1\n0.5,2\n1.2,3\n".as_bytes(), Some(0.5)) {
            Err(CliError::Csv { line, reason }) => {
                assert_eq!(line, 4);
                assert!(reason.contains("reads 1.2, expected 1"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        match read_signal_csv(csv.as_bytes(), None) {
            Err(CliError::Csv { line, reason }) => {
                assert_eq!(line, 3);
                assert!(reason.contains("--dt"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }
}
