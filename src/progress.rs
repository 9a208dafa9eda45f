//! Progress of a learning run as a person watches it: bars on a terminal, plain log lines
//! otherwise. The loop only tells events ([`Observer`]); showing them is the front end's.

use std::io::IsTerminal;
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::env::Measure;
use crate::learn::{Event, Observer};

/// How progress is shown.
#[derive(Debug, Clone)]
pub enum ProgressDisplay {
    /// Bars that redraw in place (a terminal).
    Bars(MultiProgress),
    /// One line per milestone (a log file or a pipe), on standard error.
    Lines,
    /// The same lines, handed to a function instead: a host program's own stream (Python's
    /// `sys.stderr`, which a notebook shows and the process's standard error is not).
    LinesTo(LineSink),
}

/// Where [`ProgressDisplay::LinesTo`] sends each line (without its newline).
#[derive(Clone)]
pub struct LineSink(std::sync::Arc<dyn Fn(&str) + Send + Sync>);

impl LineSink {
    pub fn new(write: impl Fn(&str) + Send + Sync + 'static) -> Self {
        LineSink(std::sync::Arc::new(write))
    }
}

impl std::fmt::Debug for LineSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("LineSink")
    }
}

impl ProgressDisplay {
    /// Bars when standard error is a terminal, lines otherwise.
    pub fn auto() -> Self {
        if std::io::stderr().is_terminal() {
            ProgressDisplay::Bars(MultiProgress::with_draw_target(ProgressDrawTarget::stderr()))
        } else {
            ProgressDisplay::Lines
        }
    }
}

/// The observer of one run; `label` prefixes its lines (e.g. `seed 3`).
pub struct RunProgress {
    label: String,
    display: ProgressDisplay,
    trial_bar: Option<ProgressBar>,
    work_bar: Option<ProgressBar>,
    started: Instant,
    last_line: Option<Instant>,
}

impl RunProgress {
    pub fn new(label: impl Into<String>, display: ProgressDisplay) -> Self {
        RunProgress {
            label: label.into(),
            display,
            trial_bar: None,
            work_bar: None,
            started: Instant::now(),
            last_line: None,
        }
    }

    fn line(&self, text: &str) {
        let stamp = format!(
            "[{:>7.1}s {}]",
            self.started.elapsed().as_secs_f64(),
            self.label
        );
        match &self.display {
            ProgressDisplay::Bars(multi) => {
                let _ = multi.println(format!("{stamp} {text}"));
            }
            ProgressDisplay::Lines => eprintln!("{stamp} {text}"),
            ProgressDisplay::LinesTo(sink) => (sink.0)(&format!("{stamp} {text}")),
        }
    }

    /// Plain lines for long work at most every 10 s, so logs stay readable.
    fn throttled_line(&mut self, text: &str) {
        if matches!(
            self.display,
            ProgressDisplay::Lines | ProgressDisplay::LinesTo(_)
        ) {
            let due = self
                .last_line
                .is_none_or(|t| t.elapsed().as_secs_f64() >= 10.0);
            if due {
                self.last_line = Some(Instant::now());
                self.line(text);
            }
        }
    }

    fn bar(&self, multi: &MultiProgress, len: u64, template: &str) -> ProgressBar {
        let bar = multi.add(ProgressBar::new(len));
        if let Ok(style) = ProgressStyle::with_template(template) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(self.label.clone());
        bar
    }

    fn work(&mut self, len: u64, message: String) {
        if let ProgressDisplay::Bars(multi) = &self.display {
            let bar = match self.work_bar.take() {
                Some(bar) => bar,
                None => self.bar(
                    multi,
                    len,
                    "{prefix:>8} {msg:<28} [{bar:30}] {pos}/{len} {elapsed}",
                ),
            };
            bar.set_length(len);
            bar.set_message(message);
            self.work_bar = Some(bar);
        }
    }
}

impl Observer for RunProgress {
    fn on(&mut self, event: Event<'_>) {
        match event {
            Event::TrialStarted {
                trial,
                trials,
                frames,
            } => {
                if let ProgressDisplay::Bars(multi) = &self.display {
                    if self.trial_bar.is_none() {
                        let bar = self.bar(
                            multi,
                            trials as u64,
                            "{prefix:>8} trials {bar:30} {pos}/{len} {msg}",
                        );
                        self.trial_bar = Some(bar);
                    }
                }
                if let Some(bar) = &self.trial_bar {
                    bar.set_position(trial.saturating_sub(1) as u64);
                    bar.set_message(format!("trial {trial}: training on {frames} frames"));
                }
                self.last_line = None;
                self.line(&format!(
                    "trial {trial}/{trials}: training on {frames} frames"
                ));
            }
            Event::Training {
                step,
                max_steps,
                probing,
                val_loss,
            } => {
                let loss = val_loss.map_or(String::new(), |l| format!(", val loss {l:.4}"));
                let what = if probing {
                    "trying initialisations"
                } else {
                    "training"
                };
                self.work(max_steps as u64, format!("{what}{loss}"));
                if let Some(bar) = &self.work_bar {
                    bar.set_position(step as u64);
                }
                self.throttled_line(&format!("  {what}: step {step}/{max_steps}{loss}"));
            }
            Event::Episode { label, step, steps } => {
                self.work(steps as u64, format!("{label} episode"));
                if let Some(bar) = &self.work_bar {
                    bar.set_position(step as u64);
                }
            }
            Event::TrialDone { record, measure } => {
                if let Some(bar) = &self.trial_bar {
                    bar.set_position(record.trial as u64);
                }
                let mark = if record.success { "success" } else { "" };
                let agreement = record.cost_agreement.map_or(String::new(), |rho| {
                    format!("; cost-task rank agreement ρ {rho:.2}")
                });
                let reward = record.reward_fit.map_or(String::new(), |fit| {
                    format!("; reward predicted to R² {:.2}", fit.r2)
                });
                let evaluation = record.evaluation.map_or(String::new(), |e| {
                    format!(
                        "; {} of {} evaluation episodes succeed",
                        e.successes, e.episodes
                    )
                });
                let score = match measure {
                    Measure::AngleError => format!("test error {:.1}°", record.score),
                    _ => format!("test {} {:.3}", measure.name(), record.score),
                };
                self.line(&format!(
                    "trial {}: {score} ({} frames; PCA {:.1} s, training {:.1} s over {} steps, control {:.1} s at {:.2} ms per decision{agreement}{reward}{evaluation}) {mark}",
                    record.trial,
                    record.frames,
                    record.pca_seconds,
                    record.train_seconds,
                    record.train_steps,
                    record.control_seconds,
                    record.control_ms_median
                ));
            }
            Event::Note { message } => self.line(message),
        }
    }
}

impl Drop for RunProgress {
    fn drop(&mut self) {
        for bar in [self.work_bar.take(), self.trial_bar.take()]
            .into_iter()
            .flatten()
        {
            bar.finish_and_clear();
        }
    }
}
