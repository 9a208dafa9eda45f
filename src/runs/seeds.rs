//! Seed lists as a person writes them, and the table of several seeds' runs.

use super::records::Summary;
use crate::{Error, Result};

/// Parses a seed list: `1..10` (inclusive, as a person reads it), `1..=10`, or `1,4,7`.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    parse_seeds_named(text, "--seeds")
}

/// [`parse_seeds`], its errors naming the list `name` (an option, a key of a file).
pub(crate) fn parse_seeds_named(text: &str, name: &str) -> Result<Vec<u64>> {
    let bad = || {
        Error::invalid(format!(
            "{name} expects a range like 1..10 or a list like 1,4,7, got '{text}'"
        ))
    };
    let number = |s: &str| s.trim().parse::<u64>().map_err(|_| bad());
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        let (a, b) = (number(a)?, number(b.trim_start_matches('='))?);
        if b < a {
            return Err(Error::invalid(format!(
                "{name} range {text} is empty (the end is below the start)"
            )));
        }
        (a..=b).collect()
    } else {
        text.split(',').map(number).collect::<Result<_>>()?
    };
    if seeds.is_empty() {
        return Err(bad());
    }
    check_distinct_seeds(&seeds, name, text)?;
    Ok(seeds)
}

/// Refuses a seed list that names a seed twice (`shown` is the list as the user wrote it).
pub(crate) fn check_distinct_seeds(seeds: &[u64], name: &str, shown: &str) -> Result<()> {
    let mut sorted = seeds.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != seeds.len() {
        return Err(Error::invalid(format!(
            "{name} lists a seed twice: '{shown}'"
        )));
    }
    Ok(())
}

/// The table of several seeds' runs, a line per seed: its first successful trial, the
/// steps of the system's clock behind it and, for each of `also_at`, behind the first trial
/// scoring at least that; its final score and its wall time.
pub fn seed_table(summaries: &[Summary], also_at: &[f64]) -> String {
    let dash = || "-".to_string();
    let mut rows = vec![["seed".to_string(), "first success".to_string()]
        .into_iter()
        .chain(also_at.iter().map(|x| format!("steps to >= {x}")))
        .chain(["steps to success", "final", "wall (s)"].map(String::from))
        .collect::<Vec<_>>()];
    for s in summaries {
        let mut row = vec![
            s.seed.to_string(),
            s.first_success_trial.map_or_else(dash, |k| k.to_string()),
        ];
        for &x in also_at {
            let hit = s.trials.iter().find(|t| t.score >= x);
            row.push(hit.map_or_else(dash, |t| t.env_steps.to_string()));
        }
        row.push(s.env_steps_to_success.map_or_else(dash, |n| n.to_string()));
        row.push(s.final_score.map_or_else(dash, |e| format!("{e:.2}")));
        row.push(format!("{:.0}", s.wall_seconds));
        rows.push(row);
    }
    let widths: Vec<usize> = (0..rows[0].len())
        .map(|i| rows.iter().map(|r| r[i].len()).max().unwrap_or(0))
        .collect();
    let lines: Vec<String> = rows
        .iter()
        .map(|r| {
            let cells: Vec<String> = r
                .iter()
                .zip(&widths)
                .map(|(c, &w)| format!("{c:>w$}"))
                .collect();
            cells.join("  ")
        })
        .collect();
    lines.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_and_ranges() {
        assert_eq!(parse_seeds("1..3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_seeds("1..=3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_seeds("5, 2").unwrap(), vec![5, 2]);
        assert!(parse_seeds("3..1").is_err());
        assert!(parse_seeds("1,1").is_err());
        assert!(parse_seeds("a..b").is_err());
    }
}
