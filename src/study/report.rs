//! A study's report, from its run folders alone: `study.csv` (one row per setting × seed),
//! `summary.md` (one row per setting, ready for a README) and `study.png`. Written from what
//! the runs recorded, so writing it again on a finished study gives the same files.

use std::fmt::Write as _;
use std::path::Path;

use super::spec::{Base, PlannedRun, Setting, Study};
use crate::env::Measure;
use crate::report::{write_study_figure, SettingBands};
use crate::runs::read_summary;
use crate::runs::{write_atomic, Aggregate, Summary, TrialSummary};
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
    /// The same judged on the evaluation episodes of those trials (a second set of starts):
    /// how many succeed, of how many; (0, 0) where the runs have none.
    pub stayed_evaluated: (usize, usize),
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
            stayed_evaluated: summary.map_or((0, 0), stays_solved_evaluated),
            wall_seconds: summary.map(|s| s.wall_seconds),
        }
    }

    /// The fraction of the evaluation episodes of the trials after the first success that
    /// succeed (none where the runs have no evaluation episodes).
    pub(crate) fn stays_solved_evaluated(&self) -> Option<f64> {
        fraction(self.stayed_evaluated)
    }

    /// The fraction of trials after the first success that succeed too.
    pub(crate) fn stays_solved(&self) -> Option<f64> {
        fraction(self.stayed)
    }
}

/// `kept / of` of a `(kept, of)` count, none of nothing.
fn fraction((kept, of): (usize, usize)) -> Option<f64> {
    (of > 0).then(|| kept as f64 / of as f64)
}

/// The trials after a run's first success (none without one): what "stays solved" is
/// judged on, by their test episodes and by their evaluation episodes.
fn after_first_success(summary: &Summary) -> impl Iterator<Item = &TrialSummary> {
    let first = summary.first_success_trial;
    summary
        .trials
        .iter()
        .filter(move |t| first.is_some_and(|f| t.trial > f))
}

/// Of the trials after a run's first success: how many succeed, and how many there are.
fn stays_solved(summary: &Summary) -> (usize, usize) {
    after_first_success(summary).fold((0, 0), |(k, n), t| (k + usize::from(t.success), n + 1))
}

/// Of the evaluation episodes of the trials after a run's first success: how many succeed,
/// and how many there are.
fn stays_solved_evaluated(summary: &Summary) -> (usize, usize) {
    after_first_success(summary)
        .filter_map(|t| t.evaluation)
        .fold((0, 0), |(k, n), e| (k + e.successes, n + e.episodes))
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
    // Each setting's statistics across its seeds, and its measure (its system's own), for
    // the per-trial table and the figure.
    let per_setting: Vec<SettingResults> = study
        .settings
        .iter()
        .map(|setting| {
            let of_setting: Vec<Summary> = runs
                .iter()
                .zip(&summaries)
                .filter(|(run, _)| run.setting == setting.name)
                .filter_map(|(_, s)| s.clone())
                .collect();
            SettingResults {
                measure: of_setting.first().map(|s| s.measure.clone()),
                aggregate: Aggregate::from_summaries(&of_setting),
                setting: setting.clone(),
            }
        })
        .collect();
    let figures = figure_groups(&per_setting);
    let summary_md = summary_markdown(study, &rows, &per_setting, &figures);
    write_atomic(&out.join("summary.md"), summary_md.as_bytes())?;
    for (file, measure, members) in &figures {
        let bands: Vec<SettingBands> = members
            .iter()
            .map(|r| SettingBands {
                name: r.setting.name.clone(),
                bands: r.aggregate.bands(),
            })
            .collect();
        write_study_figure(&out.join(file), &bands, measure, &title(study))?;
    }
    Ok(Report { rows, summary_md })
}

/// One setting's runs taken together.
struct SettingResults {
    setting: Setting,
    /// Its system's measure, once a run has recorded a trial.
    measure: Option<Measure>,
    aggregate: Aggregate,
}

/// A figure and the settings it draws: `study.png` with every setting where they share one
/// measure; else one figure per measure, `study-<first setting's folder>.png`, since scores
/// in degrees, metres and returns share no axis.
type FigureGroup<'a> = (String, Measure, Vec<&'a SettingResults>);

fn figure_groups(per_setting: &[SettingResults]) -> Vec<FigureGroup<'_>> {
    let mut groups: Vec<FigureGroup<'_>> = Vec::new();
    for results in per_setting {
        let Some(measure) = &results.measure else {
            continue;
        };
        match groups.iter_mut().find(|(_, m, _)| m == measure) {
            Some((_, _, members)) => members.push(results),
            None => groups.push((
                format!("study-{}.png", results.setting.folder),
                measure.clone(),
                vec![results],
            )),
        }
    }
    if let [(file, _, _)] = groups.as_mut_slice() {
        *file = "study.png".to_string();
    }
    groups
}

fn title(study: &Study) -> String {
    if study.file.description.trim().is_empty() {
        format!("study of {}", study.base_name())
    } else {
        study.file.description.trim().to_string()
    }
}

/// The header of `study.csv`.
pub(crate) const STUDY_CSV_HEADER: &str = "setting,seed,trials_done,first_success_trial,\
frames_to_success,env_steps_to_success,final_score,stays_solved,stays_solved_evaluated,wall_seconds";

/// `study.csv`: one row per setting × seed; empty cells where a run has no such number.
pub(crate) fn study_csv(rows: &[StudyRow]) -> String {
    let mut csv = format!("{STUDY_CSV_HEADER}\n");
    let opt = |v: Option<String>| v.unwrap_or_default();
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{}",
            csv_field(&r.setting),
            r.seed,
            r.trials_done,
            opt(r.first_success_trial.map(|v| v.to_string())),
            opt(r.frames_to_success.map(|v| v.to_string())),
            opt(r.env_steps_to_success.map(|v| v.to_string())),
            opt(r.final_score.map(|v| format!("{v}"))),
            opt(r.stays_solved().map(|v| format!("{v}"))),
            opt(r.stays_solved_evaluated().map(|v| format!("{v}"))),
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

/// A system as the report names it.
fn base_text(base: &Base) -> String {
    match base {
        Base::Preset(p) => format!("`{}` (a p2t preset)", p.name()),
        Base::Gymnasium { id, .. } => format!("`{id}` (Gymnasium)"),
    }
}

fn summary_markdown(
    study: &Study,
    rows: &[StudyRow],
    per_setting: &[SettingResults],
    figures: &[FigureGroup<'_>],
) -> String {
    let mut md = format!("# {}\n\n", title(study));
    let bases = study.bases();
    let systems = match bases.as_slice() {
        [one] => format!("Base {}", base_text(one)),
        many => format!(
            "Systems {}",
            many.iter()
                .map(|b| base_text(b))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let learner = match study.file.learner {
        Some(crate::settings::Learner::General) => "; the presets under the general learner",
        _ => "",
    };
    let default_trials = if bases.len() == 1 {
        "the base's"
    } else {
        "each system's default of"
    };
    let trials = study
        .file
        .trials
        .map_or(default_trials.to_string(), |t| t.to_string());
    let _ = writeln!(
        md,
        "{systems}{learner}; {trials} controlled trials a run; seeds {}.",
        seed_list(&study.seeds)
    );
    if !study.file.set.is_empty() {
        let _ = writeln!(md, "Every run: `{}`.", study.file.set.join("`, `"));
    }
    let measures: Vec<&Measure> = figures.iter().map(|(_, m, _)| m).collect();
    let one_measure = match measures.as_slice() {
        [] => {
            md.push_str("\nNo run has completed a trial yet.\n");
            return md;
        }
        [one] => Some(*one),
        _ => None,
    };
    let gym_only = study.settings.iter().all(|s| s.base.is_gymnasium());
    let preset_only = !study.needs_python();
    let to_success = if gym_only {
        "env steps"
    } else if preset_only {
        "frames"
    } else {
        "experience (frames of a preset, env steps of Gymnasium)"
    };
    match one_measure {
        Some(measure) => {
            let _ = writeln!(
                md,
                "Score: {}, success {}. A row's numbers are over the runs that have completed \
                 trials.\n",
                measure.name(),
                measure.success_rule()
            );
            let _ = writeln!(
                md,
                "| setting | runs done | solved | first success per seed | median first success \
                 | median {to_success} to success | median final {} | stays solved after the \
                 first success |",
                measure.name()
            );
            md.push_str("|---|---|---|---|---|---|---|---|\n");
        }
        None => {
            md.push_str(
                "Score: each system's own measure, named in its row. A row's numbers are over the \
                 runs that have completed trials.\n\n",
            );
            let _ = writeln!(
                md,
                "| setting | system | score (success) | runs done | solved | first success per \
                 seed | median first success | median {to_success} to success | median final \
                 score | stays solved after the first success |"
            );
            md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
        }
    }
    for results in per_setting {
        let setting = &results.setting;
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
                if setting.base.is_gymnasium() {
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
        let (kept_evaluated, evaluated) = started.iter().fold((0, 0), |(k, a), r| {
            (k + r.stayed_evaluated.0, a + r.stayed_evaluated.1)
        });
        let mut stays = if after == 0 {
            "–".to_string()
        } else {
            format!(
                "{kept} of {after} ({:.0} %)",
                100.0 * kept as f64 / after as f64
            )
        };
        if evaluated > 0 {
            let _ = write!(
                stays,
                "; of their evaluation episodes {kept_evaluated} of {evaluated} ({:.0} %)",
                100.0 * kept_evaluated as f64 / evaluated as f64
            );
        }
        let own = &setting.overrides[study.file.set.len()..];
        // A grid's settings are named by their overrides already.
        let name = if own.is_empty() || own.join(",").replace('"', "") == setting.name {
            setting.name.clone()
        } else {
            format!("{} (`{}`)", setting.name, own.join("`, `"))
        };
        let system = match (one_measure, &results.measure) {
            (None, Some(measure)) => format!(
                " {} | {} ({}) |",
                setting.base.name(),
                measure.name(),
                measure.success_rule()
            ),
            (None, None) => format!(" {} | – |", setting.base.name()),
            (Some(_), _) => String::new(),
        };
        let _ = writeln!(
            md,
            "| {name} |{system} {done} of {} | {solved} of {} | {per_seed} | {} | {} | {} | {stays} |",
            of.len(),
            started.len(),
            median_text(&firsts, 1),
            median_text(&costs, 0),
            median_text(&finals, 2),
        );
    }
    md.push_str(
        "\n(first success per seed: the first controlled trial that succeeds; – none; · not \
         started.)\n",
    );
    if figures.len() > 1 {
        let listed: Vec<String> = figures
            .iter()
            .map(|(file, measure, _)| format!("`{file}` ({})", measure.name()))
            .collect();
        let _ = writeln!(md, "\nFigures, one per measure: {}.", listed.join(", "));
    }
    md.push_str("\nPer trial: median score [first, third quartile], seeds succeeding.\n\n");
    let trials = per_setting
        .iter()
        .map(|r| r.aggregate.per_trial.len())
        .max()
        .unwrap_or(0);
    md.push_str("| setting |");
    for k in 1..=trials {
        let _ = write!(md, " trial {k} |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(trials));
    md.push('\n');
    for results in per_setting {
        let _ = write!(md, "| {} |", results.setting.name);
        for t in &results.aggregate.per_trial {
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
        // A setting with fewer trials so far (or none) keeps the table's columns.
        md.push_str(&" · |".repeat(trials - results.aggregate.per_trial.len()));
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
    number(crate::runs::quantile(&sorted, 0.5), decimals)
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
