//! What the learning loop tells whoever watches it, and how a watcher may stop it.

use crate::env::Measure;
use crate::runs::TrialRecord;

/// What the learning loop tells its observer.
#[derive(Debug, Clone, Copy)]
pub enum Event<'a> {
    /// A trial begins; `frames` is the data it will train on.
    TrialStarted {
        trial: usize,
        trials: usize,
        frames: usize,
    },
    /// Training progress: Adam steps so far out of the most the training can take, the
    /// initialisation probes of a cold start included (`probing` while they run), and the
    /// latest validation loss.
    Training {
        step: usize,
        max_steps: usize,
        probing: bool,
        val_loss: Option<f64>,
    },
    /// An episode is under way (`label` names it: random, test, ε-greedy).
    Episode {
        label: &'a str,
        step: usize,
        steps: usize,
    },
    /// A controlled trial is done; `measure` names what its score is.
    TrialDone {
        record: &'a TrialRecord,
        measure: &'a Measure,
    },
    /// A free-form note (data collected, resumed, files written).
    Note { message: &'a str },
}

/// Receives the loop's progress events, and may stop the run.
pub trait Observer: Send {
    fn on(&mut self, event: Event<'_>);

    /// Asked after every event (each training epoch, each decision of an episode): an error
    /// stops the run there and `learn` returns it, e.g. when the user pressed Ctrl-C in a
    /// host program that checks for it. The run folder keeps every committed trial, so the
    /// run resumes as after a kill. The default never stops.
    fn proceed(&mut self) -> crate::Result<()> {
        Ok(())
    }
}

/// Discards every event (for tests and library use).
pub struct Quiet;

impl Observer for Quiet {
    fn on(&mut self, _event: Event<'_>) {}
}

/// Tells `observer` of `event`, then asks whether to go on.
pub(crate) fn tell(observer: &mut dyn Observer, event: Event<'_>) -> crate::Result<()> {
    observer.on(event);
    observer.proceed()
}
