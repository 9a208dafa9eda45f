//! Datasets of episodes (§3): the frames the learner sees, the torques it applied, and the true
//! states (kept for evaluation and plots only, never an input to the learner).
//!
//! On disk a dataset is a folder that numpy reads as is:
//! `frames.npy` `[N, side²]` f32, `controls.npy` `[N, n_u]` f64 (row i the input applied after
//! frame i, 0 after an episode's last frame), `rewards.npy` `[N]` f64 (row i the reward of the
//! period that ended at frame i, 0 at an episode's first frame), `states.npy` `[N, S]` f64 (the
//! true state where the system reports one, `S = 0` otherwise; for p2t's arms the columns
//! `q1[,q2],w1[,w2]` of the `simulate` CSV), `angles.npy` `[N, L]` f64 (absolute link angles
//! where the system has them), `episodes.npy` `[E]` int64 (each episode's first row), and
//! `meta.json` (format version, the system's spec, the widths S and L, seed).

use std::ops::Range;
use std::path::Path;

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::npy;
use crate::env::{Env, SystemSpec};
use crate::{Error, Result};

/// Version of the on-disk dataset layout; bumped on any incompatible change (2: the system's
/// spec instead of a preset, rewards and link angles).
pub(crate) const DATASET_FORMAT_VERSION: u32 = 2;

/// What `meta.json` records about a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetMeta {
    /// [`DATASET_FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The system the frames were taken of.
    pub system: SystemSpec,
    /// Values of the true state per row (0 for a system that reports none).
    pub state_dim: usize,
    /// Link angles per row (0 for a system without them).
    pub n_links: usize,
    /// Seed of the random generator that chose the first episodes' torques.
    pub seed: u64,
}

/// One episode: `steps + 1` frames, and per frame the true state and link angles (where the
/// system reports them), the input applied after it (the last is 0) and the reward of the
/// period that led to it (the first is 0).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Episode {
    /// `(steps + 1) × side²` row-major frames.
    pub frames: Vec<f32>,
    /// `(steps + 1) × state_dim` true states (empty for a system without one).
    pub states: Vec<f64>,
    /// `(steps + 1) × n_controls` applied (clamped) inputs.
    pub controls: Vec<f64>,
    /// `steps + 1` rewards.
    pub rewards: Vec<f64>,
    /// `(steps + 1) × n_links` absolute link angles (empty for a system without them).
    pub angles: Vec<f64>,
}

impl Episode {
    /// Frames recorded.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the episode holds no frame.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// The episode seen in a mirror ([`Dataset::with_mirror`]): each `side × side` frame
    /// flipped left to right and each input negated, the rest as it is.
    pub fn mirrored(&self, side: usize) -> Episode {
        let mut episode = self.clone();
        for row in episode.frames.chunks_exact_mut(side.max(1)) {
            row.reverse();
        }
        episode.controls.iter_mut().for_each(|u| *u = -*u);
        episode
    }

    /// The return: the sum of the rewards.
    pub(crate) fn total_reward(&self) -> f64 {
        self.rewards.iter().sum()
    }
}

/// A training example of eq. 6, by row: frames `prev` (x_{t−1}), `now` (x_t) and `next`
/// (x_{t+1}), and the control `u_t` of row `now`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Triple {
    pub prev: usize,
    pub now: usize,
    pub next: usize,
}

/// Runs one episode of `steps` control periods, asking `policy` for each input; fewer where
/// the system ends the episode itself ([`crate::env::Step::terminated`]): its last frame is
/// the one after that period.
///
/// The system is reset with `start`, the episode's own seeded stream (design §3: p2t's arms
/// start at rest; other systems may start where they like). `policy(t, frames)` sees the
/// episode's frames so far (`t + 1` of them, row-major) and returns the input to hold over
/// period `t`; the system clamps it and the applied input is recorded. This is the one
/// recorder for random, ε-greedy and greedy test episodes.
pub fn record_episode(
    env: &mut dyn Env,
    steps: usize,
    start: &mut dyn RngCore,
    mut policy: impl FnMut(usize, &[f32]) -> Result<Vec<f64>>,
) -> Result<Episode> {
    env.reset(start)?;
    let n_u = env.n_controls();
    let mut episode = Episode {
        controls: Vec::with_capacity((steps + 1) * n_u),
        rewards: Vec::with_capacity(steps + 1),
        ..Episode::default()
    };
    record_frame(env, &mut episode, 0.0)?;
    for t in 0..steps {
        let u = policy(t, &episode.frames)?;
        let step = env.step(&u)?;
        if step.applied.len() != n_u {
            return Err(Error::invalid(format!(
                "system '{}' applied {} input(s), its spec has {n_u}",
                env.spec().name,
                step.applied.len()
            )));
        }
        episode.controls.extend_from_slice(&step.applied);
        record_frame(env, &mut episode, step.reward)?;
        if step.terminated {
            break;
        }
    }
    episode.controls.extend(std::iter::repeat_n(0.0, n_u));
    Ok(episode)
}

/// Appends the current frame, state, angles and `reward` of `env` to `episode`, checking the
/// frame's size and values (a system outside the crate may render anything).
fn record_frame(env: &dyn Env, episode: &mut Episode, reward: f64) -> Result<()> {
    let frame = env.render();
    let side = env.image_side();
    if frame.len() != side * side {
        return Err(Error::invalid(format!(
            "system '{}' rendered {} pixels, its spec promises {side}×{side}",
            env.spec().name,
            frame.len()
        )));
    }
    if !reward.is_finite() {
        return Err(Error::NonFinite(format!(
            "reward {reward} of system '{}'",
            env.spec().name
        )));
    }
    episode.frames.extend(frame);
    if let Some(state) = env.state() {
        episode.states.extend_from_slice(state);
    }
    if let Some(angles) = env.link_angles() {
        episode.angles.extend(angles);
    }
    episode.rewards.push(reward);
    Ok(())
}

/// `episodes` episodes of `steps` periods under uniform random torques within the limits, a
/// fresh draw per joint and period (trial 0 of Algorithm 1; design §7, §8). `start` is the
/// stream the episodes' resets draw from, one after another.
pub fn collect_random<R: Rng + ?Sized>(
    env: &mut dyn Env,
    episodes: usize,
    steps: usize,
    rng: &mut R,
    start: &mut dyn RngCore,
) -> Result<Vec<Episode>> {
    collect_random_held(env, episodes, steps, 1, rng, start)
}

/// Like [`collect_random`], but each random torque is held for `hold` periods before the next
/// draw. White noise pumps little energy into a pendulum under gravity; a torque held for a few
/// periods swings it far higher (design §8: 75–92° of reach with a fresh draw per period,
/// 134–180° when held for 3). `hold = 1` draws exactly as [`collect_random`].
pub fn collect_random_held<R: Rng + ?Sized>(
    env: &mut dyn Env,
    episodes: usize,
    steps: usize,
    hold: usize,
    rng: &mut R,
    start: &mut dyn RngCore,
) -> Result<Vec<Episode>> {
    if hold == 0 {
        return Err(Error::invalid("hold must be at least 1 period, got 0"));
    }
    let limits = env.torque_limits().to_vec();
    (0..episodes)
        .map(|_| {
            let mut held: Vec<f64> = Vec::new();
            record_episode(env, steps, start, |t, _| {
                if t % hold == 0 {
                    held = limits.iter().map(|&l| rng.random_range(-l..=l)).collect();
                }
                Ok(held.clone())
            })
        })
        .collect()
}

/// Frames, true states and controls of a sequence of episodes, with their metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    meta: DatasetMeta,
    frames: Vec<f32>,
    states: Vec<f64>,
    controls: Vec<f64>,
    rewards: Vec<f64>,
    angles: Vec<f64>,
    episode_starts: Vec<usize>,
}

impl Dataset {
    /// An empty dataset for frames of `env`, whose first torques come from `seed`.
    pub fn for_env(env: &dyn Env, seed: u64) -> Result<Self> {
        Dataset::new(env.spec().clone(), env.state_dim(), env.n_links(), seed)
    }

    /// An empty dataset of `system` with `state_dim` state values and `n_links` link angles
    /// per row (the spec is validated).
    pub fn new(system: SystemSpec, state_dim: usize, n_links: usize, seed: u64) -> Result<Self> {
        system.validate()?;
        Ok(Dataset::with_meta(DatasetMeta {
            format_version: DATASET_FORMAT_VERSION,
            system,
            state_dim,
            n_links,
            seed,
        }))
    }

    /// An empty dataset with the same metadata.
    pub(crate) fn empty_like(&self) -> Dataset {
        Dataset::with_meta(self.meta.clone())
    }

    /// An empty dataset with metadata `meta` (already validated).
    fn with_meta(meta: DatasetMeta) -> Dataset {
        Dataset {
            meta,
            frames: Vec::new(),
            states: Vec::new(),
            controls: Vec::new(),
            rewards: Vec::new(),
            angles: Vec::new(),
            episode_starts: Vec::new(),
        }
    }

    /// The system the frames were taken of.
    pub fn system(&self) -> &SystemSpec {
        &self.meta.system
    }

    /// The metadata written to `meta.json`.
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// Pixels per frame, `side²`.
    pub fn frame_len(&self) -> usize {
        self.meta.system.frame_len()
    }

    /// Side of the square frames.
    pub fn image_side(&self) -> usize {
        self.meta.system.image_side
    }

    /// Torque inputs per row.
    pub fn n_controls(&self) -> usize {
        self.meta.system.n_controls
    }

    /// Values of the true state per row (0 for a system without one).
    pub fn state_dim(&self) -> usize {
        self.meta.state_dim
    }

    /// Link angles per row (0 for a system without them).
    pub fn n_links(&self) -> usize {
        self.meta.n_links
    }

    /// Number of frames (rows).
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Steps of the system's own clock this experience took: every control period of every
    /// episode (each frame but an episode's first) times the spec's `steps_per_decision`.
    pub fn env_steps(&self) -> usize {
        (self.len() - self.episode_starts.len()) * self.meta.system.steps_per_decision
    }

    /// Whether the dataset holds no frame.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// All frames, `len × side²` row-major.
    pub fn frames(&self) -> &[f32] {
        &self.frames
    }

    /// Frame `i`.
    pub fn frame(&self, i: usize) -> &[f32] {
        let d = self.frame_len();
        &self.frames[i * d..(i + 1) * d]
    }

    /// True state at row `i` (evaluation and plots only).
    pub fn state(&self, i: usize) -> &[f64] {
        let s = self.state_dim();
        &self.states[i * s..(i + 1) * s]
    }

    /// Torque applied after frame `i`.
    pub fn control(&self, i: usize) -> &[f64] {
        let n = self.n_controls();
        &self.controls[i * n..(i + 1) * n]
    }

    /// All controls, `len × links`.
    pub fn controls(&self) -> &[f64] {
        &self.controls
    }

    /// All true states, `len × state_dim`.
    pub fn states(&self) -> &[f64] {
        &self.states
    }

    /// All rewards, one per row.
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// All absolute link angles, `len × n_links`.
    pub fn angles(&self) -> &[f64] {
        &self.angles
    }

    /// Rows `rows` as an episode.
    pub fn episode(&self, rows: Range<usize>) -> Episode {
        let slice =
            |values: &[f64], width: usize| values[rows.start * width..rows.end * width].to_vec();
        Episode {
            frames: self.frames[rows.start * self.frame_len()..rows.end * self.frame_len()]
                .to_vec(),
            states: slice(&self.states, self.state_dim()),
            controls: slice(&self.controls, self.n_controls()),
            rewards: slice(&self.rewards, 1),
            angles: slice(&self.angles, self.n_links()),
        }
    }

    /// First row of each episode.
    pub fn episode_starts(&self) -> &[usize] {
        &self.episode_starts
    }

    /// The rows a step's reward led to: every row but the episode starts, whose reward no
    /// step earned (the cost agreement and the blur choice rank these).
    pub fn rewarded_rows(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).filter(|row| self.episode_starts.binary_search(row).is_err())
    }

    /// The rows of each episode.
    pub fn episodes(&self) -> impl Iterator<Item = Range<usize>> + '_ {
        let ends = self
            .episode_starts
            .iter()
            .skip(1)
            .copied()
            .chain(std::iter::once(self.len()));
        self.episode_starts
            .iter()
            .copied()
            .zip(ends)
            .map(|(s, e)| s..e)
    }

    /// Appends an episode, checking that its parts agree with this dataset's shapes.
    pub fn push_episode(&mut self, episode: Episode) -> Result<()> {
        let n = episode.rewards.len();
        let consistent = n > 0
            && episode.frames.len() == n * self.frame_len()
            && episode.states.len() == n * self.state_dim()
            && episode.controls.len() == n * self.n_controls()
            && episode.angles.len() == n * self.n_links();
        if !consistent {
            return Err(Error::invalid(format!(
                "episode of {n} rewards, {} frame values, {} state values, {} control values and \
                 {} angles does not match frames of {} pixels, states of {}, {} control(s) and \
                 {} angle(s) per row",
                episode.frames.len(),
                episode.states.len(),
                episode.controls.len(),
                episode.angles.len(),
                self.frame_len(),
                self.state_dim(),
                self.n_controls(),
                self.n_links()
            )));
        }
        self.episode_starts.push(self.len());
        self.frames.extend_from_slice(&episode.frames);
        self.states.extend_from_slice(&episode.states);
        self.controls.extend_from_slice(&episode.controls);
        self.rewards.extend_from_slice(&episode.rewards);
        self.angles.extend_from_slice(&episode.angles);
        Ok(())
    }

    /// This dataset with every episode also seen in a mirror: each frame flipped left to right
    /// and each input negated, appended after the originals. For a system whose camera looks
    /// square-on at a left–right symmetric scene (p2t's arms and cart-pole: a push to the
    /// right in the mirror is a push to the left), the mirrored episodes are episodes the
    /// system could have given, so a model trained on both sees the top's two sides equally
    /// and cannot prefer one. The true states, rewards and angles are copied unchanged: they
    /// are for scoring and records, which read the originals; training never reads them.
    pub fn with_mirror(&self) -> Result<Dataset> {
        let side = self.image_side();
        let mut both = self.clone();
        for rows in self.episodes() {
            both.push_episode(self.episode(rows).mirrored(side))?;
        }
        Ok(both)
    }

    /// Appends several episodes.
    pub fn extend(&mut self, episodes: impl IntoIterator<Item = Episode>) -> Result<()> {
        episodes.into_iter().try_for_each(|e| self.push_episode(e))
    }

    /// Appends every episode of `other`, which must have frames of the same environment.
    pub fn append(&mut self, other: &Dataset) -> Result<()> {
        let same = other.meta.system == self.meta.system
            && other.meta.state_dim == self.meta.state_dim
            && other.meta.n_links == self.meta.n_links;
        if !same {
            return Err(Error::invalid(
                "cannot append a dataset of a different system",
            ));
        }
        let offset = self.len();
        self.episode_starts
            .extend(other.episode_starts.iter().map(|s| s + offset));
        self.frames.extend_from_slice(&other.frames);
        self.states.extend_from_slice(&other.states);
        self.controls.extend_from_slice(&other.controls);
        self.rewards.extend_from_slice(&other.rewards);
        self.angles.extend_from_slice(&other.angles);
        Ok(())
    }

    /// The training triples `(t−1, t, t+1)` of eq. 6, none crossing an episode boundary, with
    /// `x_{−1} = x_0` at each episode's start (the system starts at rest, so that is the true
    /// previous frame). An episode of `n` frames gives `n − 1` triples.
    pub fn triples(&self) -> Vec<Triple> {
        self.episodes()
            .flat_map(|rows| {
                let start = rows.start;
                rows.clone().skip(1).map(move |next| Triple {
                    prev: (next - 1).saturating_sub(1).max(start),
                    now: next - 1,
                    next,
                })
            })
            .collect()
    }

    /// Writes the dataset into folder `dir` (created if missing).
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let n = self.len();
        npy::write_f32(
            &dir.join("frames.npy"),
            &[n, self.frame_len()],
            &self.frames,
        )?;
        npy::write_f64(
            &dir.join("states.npy"),
            &[n, self.state_dim()],
            &self.states,
        )?;
        npy::write_f64(
            &dir.join("controls.npy"),
            &[n, self.n_controls()],
            &self.controls,
        )?;
        npy::write_f64(&dir.join("rewards.npy"), &[n], &self.rewards)?;
        npy::write_f64(&dir.join("angles.npy"), &[n, self.n_links()], &self.angles)?;
        let starts: Vec<i64> = self.episode_starts.iter().map(|&s| s as i64).collect();
        npy::write_i64(&dir.join("episodes.npy"), &[starts.len()], &starts)?;
        let meta_path = dir.join("meta.json");
        let json = serde_json::to_string_pretty(&self.meta)
            .map_err(|e| Error::invalid(format!("meta.json: {e}")))?;
        std::fs::write(&meta_path, json + "\n").map_err(|e| Error::io(&meta_path, e))
    }

    /// Reads a dataset folder written by [`Dataset::save`], checking that the files agree.
    pub fn load(dir: &Path) -> Result<Self> {
        let meta_path = dir.join("meta.json");
        let text = std::fs::read_to_string(&meta_path).map_err(|e| Error::io(&meta_path, e))?;
        let corrupt = |path: &Path, message: String| Error::Corrupt {
            path: path.to_path_buf(),
            message,
        };
        let meta: DatasetMeta =
            serde_json::from_str(&text).map_err(|e| corrupt(&meta_path, e.to_string()))?;
        if meta.format_version != DATASET_FORMAT_VERSION {
            return Err(corrupt(
                &meta_path,
                format!(
                    "dataset format version {} is not the supported {DATASET_FORMAT_VERSION}",
                    meta.format_version
                ),
            ));
        }
        let mut dataset =
            Dataset::new(meta.system.clone(), meta.state_dim, meta.n_links, meta.seed)
                .map_err(|e| corrupt(&meta_path, format!("system.{e}")))?;
        let frames_path = dir.join("frames.npy");
        let frames = npy::read_f32(&frames_path)?;
        let n = frames.shape.first().copied().unwrap_or(0);
        let expect = |path: &Path, shape: &[usize], want: [usize; 2]| -> Result<()> {
            if shape == want {
                Ok(())
            } else {
                Err(corrupt(
                    path,
                    format!("has shape {shape:?}, expected {want:?}"),
                ))
            }
        };
        expect(&frames_path, &frames.shape, [n, dataset.frame_len()])?;
        let states_path = dir.join("states.npy");
        let states = npy::read_f64(&states_path)?;
        expect(&states_path, &states.shape, [n, dataset.state_dim()])?;
        let controls_path = dir.join("controls.npy");
        let controls = npy::read_f64(&controls_path)?;
        expect(&controls_path, &controls.shape, [n, dataset.n_controls()])?;
        let angles_path = dir.join("angles.npy");
        let angles = npy::read_f64(&angles_path)?;
        expect(&angles_path, &angles.shape, [n, dataset.n_links()])?;
        let rewards_path = dir.join("rewards.npy");
        let rewards = npy::read_f64(&rewards_path)?;
        if rewards.shape != [n] {
            return Err(corrupt(
                &rewards_path,
                format!("has shape {:?}, expected [{n}]", rewards.shape),
            ));
        }
        let episodes_path = dir.join("episodes.npy");
        let starts = npy::read_i64(&episodes_path)?;
        let starts_ok = starts.shape.len() == 1
            && (n == 0 || starts.data.first() == Some(&0))
            && starts.data.windows(2).all(|w| w[0] < w[1])
            && starts.data.iter().all(|&s| s >= 0 && (s as usize) < n);
        if !starts_ok {
            return Err(corrupt(
                &episodes_path,
                format!(
                    "episode starts {:?} are not increasing rows of 0..{n} beginning at 0",
                    starts.data
                ),
            ));
        }
        dataset.frames = frames.data;
        dataset.states = states.data;
        dataset.controls = controls.data;
        dataset.rewards = rewards.data;
        dataset.angles = angles.data;
        dataset.episode_starts = starts.data.iter().map(|&s| s as usize).collect();
        Ok(dataset)
    }
}
