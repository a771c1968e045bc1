//! Signals from CSV files.

use std::io::Read;

use stl_core::Signal;

use crate::error::CliError;

/// Reads a signal from CSV: the header names the components; a column `t` or `time`, if
/// present, is the sample index and must read `0, 1, 2, ...`; it is not part of the signal.
pub fn read_signal_csv(reader: impl Read) -> Result<Signal, CliError> {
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
            if Some(k) == time_col && v != row as f64 {
                return Err(csv_error(
                    line,
                    format!("time column `{}` reads {field}, expected {row}", names[k]),
                ));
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

fn csv_error(line: usize, reason: String) -> CliError {
    CliError::Csv { line, reason }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_columns_and_checks_the_time_column() {
        let s = read_signal_csv("t,x,y\n0,1.0,2.0\n1,1.5,2.5\n".as_bytes()).unwrap();
        assert_eq!(s.names(), &["x".to_string(), "y".to_string()]);
        assert_eq!(s.column("x").unwrap(), &[1.0, 1.5]);
        match read_signal_csv("t,x\n0,1\n2,3\n".as_bytes()) {
            Err(CliError::Csv { line, reason }) => {
                assert_eq!(line, 3);
                assert!(reason.contains("expected 1"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }
}
