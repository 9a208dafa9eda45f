//! A study's report, from its run folders alone: `study.csv` (one row per setting × seed),
//! `summary.md` (one row per setting, ready for a README) and `study.png`. Written from what
//! the runs recorded, so writing it again on a finished study gives the same files.

use std::fmt::Write as _;
use std::path::Path;

use super::run::read_summary;
use super::spec::{Base, PlannedRun, Study};
use crate::env::Measure;
use crate::learn::{write_atomic, Aggregate, Summary};
use crate::report::{write_study_figure, SettingBands};
use crate::Result;

/// One run of the study as `study.csv` holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRow {
    pub setting: String,
    pub seed: u64,
    /// Controlled trials committed (0: not started).
    pub trials_done: usize,
    pub first_success_trial: Option<usize>,
    pub frames_to_success: Option<usize>,
    pub env_steps_to_success: Option<usize>,
    pub final_score: Option<f64>,
    /// Successful trials after the first success, and how many trials came after it.
    pub stayed: (usize, usize),
    pub wall_seconds: Option<f64>,
}

impl StudyRow {
    fn of(run: &PlannedRun, summary: Option<&Summary>) -> StudyRow {
        let stayed = summary.map_or((0, 0), stays_solved);
        StudyRow {
            setting: run.setting.clone(),
            seed: run.seed,
            trials_done: summary.map_or(0, |s| s.trials.len()),
            first_success_trial: summary.and_then(|s| s.first_success_trial),
            frames_to_success: summary.and_then(|s| s.frames_to_success),
            env_steps_to_success: summary.and_then(|s| s.env_steps_to_success),
            final_score: summary.and_then(|s| s.final_score),
            stayed,
            wall_seconds: summary.map(|s| s.wall_seconds),
        }
    }

    /// The fraction of trials after the first success that succeed too.
    pub fn stays_solved(&self) -> Option<f64> {
        let (kept, after) = self.stayed;
        (after > 0).then(|| kept as f64 / after as f64)
    }
}

/// Of the trials after a run's first success: how many succeed, and how many there are.
fn stays_solved(summary: &Summary) -> (usize, usize) {
    let Some(first) = summary.first_success_trial else {
        return (0, 0);
    };
    let after: Vec<_> = summary.trials.iter().filter(|t| t.trial > first).collect();
    (after.iter().filter(|t| t.success).count(), after.len())
}

/// What the report found: every row, and the runs that have not finished.
#[derive(Debug, Clone)]
pub struct Report {
    pub rows: Vec<StudyRow>,
    pub summary_md: String,
}

/// Reads every run folder of the study in `out` and writes `study.csv`, `summary.md` and
/// `study.png` there.
pub fn write_report(study: &Study, out: &Path) -> Result<Report> {
    let runs = study.runs(out);
    let summaries: Vec<Option<Summary>> = runs
        .iter()
        .map(|run| read_summary(&run.dir))
        .collect::<Result<_>>()?;
    let rows: Vec<StudyRow> = runs
        .iter()
        .zip(&summaries)
        .map(|(run, summary)| StudyRow::of(run, summary.as_ref()))
        .collect();
    write_atomic(&out.join("study.csv"), study_csv(&rows).as_bytes())?;
    let measure = summaries.iter().flatten().map(|s| s.measure.clone()).next();
    // Each setting's statistics across its seeds, for the per-trial table and the figure.
    let per_setting: Vec<(String, Aggregate)> = study
        .settings
        .iter()
        .map(|setting| {
            let of_setting: Vec<Summary> = runs
                .iter()
                .zip(&summaries)
                .filter(|(run, _)| run.setting == setting.name)
                .filter_map(|(_, s)| s.clone())
                .collect();
            (setting.name.clone(), Aggregate::from_summaries(&of_setting))
        })
        .collect();
    let summary_md = summary_markdown(study, &rows, measure.as_ref(), &per_setting);
    write_atomic(&out.join("summary.md"), summary_md.as_bytes())?;
    if let Some(measure) = &measure {
        let bands: Vec<SettingBands> = per_setting
            .iter()
            .map(|(name, aggregate)| SettingBands {
                name: name.clone(),
                bands: aggregate.bands(),
            })
            .collect();
        write_study_figure(&out.join("study.png"), &bands, measure, &title(study))?;
    }
    Ok(Report { rows, summary_md })
}

fn title(study: &Study) -> String {
    if study.file.description.trim().is_empty() {
        format!("study of {}", study.base_name())
    } else {
        study.file.description.trim().to_string()
    }
}

/// The header of `study.csv`.
pub const STUDY_CSV_HEADER: &str = "setting,seed,trials_done,first_success_trial,\
frames_to_success,env_steps_to_success,final_score,stays_solved,wall_seconds";

/// `study.csv`: one row per setting × seed; empty cells where a run has no such number.
pub fn study_csv(rows: &[StudyRow]) -> String {
    let mut csv = format!("{STUDY_CSV_HEADER}\n");
    let opt = |v: Option<String>| v.unwrap_or_default();
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{}",
            csv_field(&r.setting),
            r.seed,
            r.trials_done,
            opt(r.first_success_trial.map(|v| v.to_string())),
            opt(r.frames_to_success.map(|v| v.to_string())),
            opt(r.env_steps_to_success.map(|v| v.to_string())),
            opt(r.final_score.map(|v| format!("{v}"))),
            opt(r.stays_solved().map(|v| format!("{v}"))),
            opt(r.wall_seconds.map(|v| format!("{v:.1}"))),
        );
    }
    csv
}

/// A setting name as a CSV field: quoted where it holds a comma or a quote.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

fn summary_markdown(
    study: &Study,
    rows: &[StudyRow],
    measure: Option<&Measure>,
    per_setting: &[(String, Aggregate)],
) -> String {
    let mut md = format!("# {}\n\n", title(study));
    let base = match &study.base {
        Base::Preset(p) => format!("`{}` (a p2t preset)", p.name()),
        Base::Gymnasium { id, .. } => format!("`{id}` (Gymnasium)"),
    };
    let trials = study
        .file
        .trials
        .map_or("the base's".to_string(), |t| t.to_string());
    let _ = writeln!(
        md,
        "Base {base}; {trials} controlled trials a run; seeds {}.",
        seed_list(&study.seeds)
    );
    if !study.file.set.is_empty() {
        let _ = writeln!(md, "Every run: `{}`.", study.file.set.join("`, `"));
    }
    let Some(measure) = measure else {
        md.push_str("\nNo run has completed a trial yet.\n");
        return md;
    };
    let gym = matches!(study.base, Base::Gymnasium { .. });
    let _ = writeln!(
        md,
        "Score: {}, success {}. A row's numbers are over the runs that have completed trials.\n",
        measure.name(),
        measure.success_rule()
    );
    let to_success = if gym { "env steps" } else { "frames" };
    let _ = writeln!(
        md,
        "| setting | runs done | solved | first success per seed | median first success | \
         median {to_success} to success | median final {} | stays solved after the first success |",
        measure.name()
    );
    md.push_str("|---|---|---|---|---|---|---|---|\n");
    for setting in &study.settings {
        let of: Vec<&StudyRow> = rows.iter().filter(|r| r.setting == setting.name).collect();
        let full = study.run_trials(setting, study.seeds[0]).ok();
        let done = of
            .iter()
            .filter(|r| full.is_some_and(|t| r.trials_done >= t))
            .count();
        let started: Vec<&&StudyRow> = of.iter().filter(|r| r.trials_done > 0).collect();
        let solved = started
            .iter()
            .filter(|r| r.first_success_trial.is_some())
            .count();
        let per_seed = of
            .iter()
            .map(|r| match (r.trials_done, r.first_success_trial) {
                (0, _) => "·".to_string(),
                (_, Some(k)) => k.to_string(),
                (_, None) => "–".to_string(),
            })
            .collect::<Vec<_>>()
            .join(", ");
        let firsts: Vec<f64> = started
            .iter()
            .filter_map(|r| r.first_success_trial.map(|k| k as f64))
            .collect();
        let costs: Vec<f64> = started
            .iter()
            .filter_map(|r| {
                if gym {
                    r.env_steps_to_success
                } else {
                    r.frames_to_success
                }
            })
            .map(|v| v as f64)
            .collect();
        let finals: Vec<f64> = started.iter().filter_map(|r| r.final_score).collect();
        let (kept, after) = started
            .iter()
            .fold((0, 0), |(k, a), r| (k + r.stayed.0, a + r.stayed.1));
        let stays = if after == 0 {
            "–".to_string()
        } else {
            format!(
                "{kept} of {after} ({:.0} %)",
                100.0 * kept as f64 / after as f64
            )
        };
        let own = &setting.overrides[study.file.set.len()..];
        // A grid's settings are named by their overrides already.
        let name = if own.is_empty() || own.join(",").replace('"', "") == setting.name {
            setting.name.clone()
        } else {
            format!("{} (`{}`)", setting.name, own.join("`, `"))
        };
        let _ = writeln!(
            md,
            "| {name} | {done} of {} | {solved} of {} | {per_seed} | {} | {} | {} | {stays} |",
            of.len(),
            started.len(),
            median_text(&firsts, 1),
            median_text(&costs, 0),
            median_text(&finals, 2),
        );
    }
    md.push_str(
        "\n(first success per seed: the first controlled trial that succeeds; – none; · not \
         started.)\n\nPer trial: median score [first, third quartile], seeds succeeding.\n\n",
    );
    let trials = per_setting
        .iter()
        .map(|(_, a)| a.per_trial.len())
        .max()
        .unwrap_or(0);
    md.push_str("| setting |");
    for k in 1..=trials {
        let _ = write!(md, " trial {k} |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(trials));
    md.push('\n');
    for (name, aggregate) in per_setting {
        let _ = write!(md, "| {name} |");
        for t in &aggregate.per_trial {
            let successes = (t.success_rate * t.runs as f64).round() as usize;
            let _ = write!(
                md,
                " {} [{}, {}], {successes}/{} |",
                number(t.median_score, 2),
                number(t.q1_score, 2),
                number(t.q3_score, 2),
                t.runs
            );
        }
        md.push('\n');
    }
    md
}

fn median_text(values: &[f64], decimals: usize) -> String {
    if values.is_empty() {
        return "–".to_string();
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    number(crate::learn::quantile(&sorted, 0.5), decimals)
}

fn number(v: f64, decimals: usize) -> String {
    format!("{v:.decimals$}")
}

/// Seeds as a person writes them: `1–5`, or `1, 4, 7`.
fn seed_list(seeds: &[u64]) -> String {
    let consecutive = seeds.windows(2).all(|w| w[1] == w[0] + 1);
    match seeds {
        [one] => one.to_string(),
        [first, .., last] if consecutive => format!("{first}–{last} ({})", seeds.len()),
        _ => seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", "),
    }
}
