//! Reading numeric CSV files with errors that name the file, line and field.

use std::path::Path;

use crate::{Error, Result};

/// Reads a controls file: one row per control period, one column per torque, an optional
/// header line. Every value must be a finite number.
pub fn read_controls_csv(path: &Path, n_controls: usize) -> Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let rows = parse_rows(path, &text, n_controls)?;
    if rows.is_empty() {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            message: "no control rows".into(),
        });
    }
    Ok(rows)
}

/// Parses `text` as rows of exactly `columns` finite numbers. A first line that is not numeric
/// is taken as a header; blank lines are skipped.
pub(crate) fn parse_rows(path: &Path, text: &str, columns: usize) -> Result<Vec<Vec<f64>>> {
    let mut rows = Vec::new();
    for (index, line) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if rows.is_empty() && index == first_content_line(text) && is_header(&fields) {
            continue;
        }
        let parse_err = |message: String| Error::Parse {
            path: path.to_path_buf(),
            line: line_no,
            message,
        };
        if fields.len() != columns {
            return Err(parse_err(format!(
                "expected {columns} column(s), found {}",
                fields.len()
            )));
        }
        let row = fields
            .iter()
            .enumerate()
            .map(|(col, field)| {
                parse_finite(field).map_err(|m| parse_err(format!("field {}: {m}", col + 1)))
            })
            .collect::<Result<Vec<f64>>>()?;
        rows.push(row);
    }
    Ok(rows)
}

fn first_content_line(text: &str) -> usize {
    text.lines().position(|l| !l.trim().is_empty()).unwrap_or(0)
}

/// A header has at least one field that starts like a name rather than a number.
fn is_header(fields: &[&str]) -> bool {
    fields.iter().any(|f| {
        f.chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && f.parse::<f64>().is_err()
    })
}

/// Parses a finite number, with a message for anything else.
pub(crate) fn parse_finite(field: &str) -> std::result::Result<f64, String> {
    match field.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(format!("'{field}' is not finite ({v})")),
        Err(_) => Err(format!("'{field}' is not a number")),
    }
}

/// Parses a comma-separated list of finite numbers such as `--init 0.1,0`.
pub fn parse_number_list(text: &str, what: &str) -> Result<Vec<f64>> {
    text.split(',')
        .enumerate()
        .map(|(i, f)| {
            parse_finite(f.trim())
                .map_err(|m| Error::invalid(format!("{what}: value {}: {m}", i + 1)))
        })
        .collect()
}
