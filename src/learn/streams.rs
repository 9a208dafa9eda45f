//! The random streams every draw of a run comes from: one ChaCha stream per purpose, trial
//! and episode, all from the run's seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The purposes random draws serve; each gets its own ChaCha stream per trial, so that a
/// resumed trial draws exactly what an uninterrupted one would.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Torques of the random trial and the ε of ε-greedy episodes.
    Explore = 1,
    /// Greedy test episodes (the controller's first, non-zero start).
    Test = 2,
    /// Orthogonal initialisation of fresh networks.
    Init = 3,
    /// Validation split and minibatch order.
    Train = 4,
    /// Where the system starts each data episode (for systems with random starts).
    Start = 5,
    /// Where the system starts each greedy test episode.
    TestStart = 6,
    /// The reward head's initialisation, validation split and minibatch order.
    Reward = 7,
    /// Evaluation episodes after the run (the controller's first start): a second set of
    /// starts, independent of the test episodes', that nothing learns from.
    Evaluate = 8,
    /// Where the system starts each evaluation episode.
    EvaluateStart = 9,
}

/// The generator for `stream` of `trial` (and its `index`-th episode), from the run's seed.
pub(crate) fn stream_rng(seed: u64, stream: Stream, trial: usize, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(((trial as u64) << 32) | (index << 8) | stream as u64);
    rng
}

impl Stream {
    /// This stream's generator for `trial` and episode `index`, from `seed`.
    pub fn rng(self, seed: u64, trial: usize, index: u64) -> ChaCha8Rng {
        stream_rng(seed, self, trial, index)
    }
}
