//! Datasets of episodes (§3): the frames the learner sees, the torques it applied, and the true
//! states (kept for evaluation and plots only, never an input to the learner).
//!
//! On disk a dataset is a folder that numpy reads as is:
//! `frames.npy` `[N, side²]` f32, `states.npy` `[N, 2·links]` f64 (columns `q1[,q2],w1[,w2]` as
//! in the `simulate` CSV), `controls.npy` `[N, links]` f64 (row i the torque applied after frame
//! i, 0 after an episode's last frame), `episodes.npy` `[E]` int64 (each episode's first row),
//! and `meta.json` (format version, preset, full environment configuration, seed).

use std::ops::Range;
use std::path::Path;

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::npy;
use crate::env::{Env, EnvConfig, Preset};
use crate::{Error, Result};

/// Version of the on-disk dataset layout; bumped on any incompatible change.
pub const DATASET_FORMAT_VERSION: u32 = 1;

/// What `meta.json` records about a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetMeta {
    /// [`DATASET_FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The preset the environment came from, if any.
    pub preset: Option<Preset>,
    /// The full physical and camera configuration the frames were taken with.
    pub env: EnvConfig,
    /// Seed of the random generator that chose the first episodes' torques.
    pub seed: u64,
}

/// One episode from rest: `steps + 1` frames, states and controls (the last control is 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// `(steps + 1) × side²` row-major frames.
    pub frames: Vec<f32>,
    /// `(steps + 1) × state_dim` true states.
    pub states: Vec<f64>,
    /// `(steps + 1) × n_controls` applied (clamped) torques.
    pub controls: Vec<f64>,
}

/// A training example of eq. 6, by row: frames `prev` (x_{t−1}), `now` (x_t) and `next`
/// (x_{t+1}), and the control `u_t` of row `now`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Triple {
    pub prev: usize,
    pub now: usize,
    pub next: usize,
}

/// Runs one episode of `steps` control periods from rest (§3), asking `policy` for each torque.
///
/// `policy(t, frames)` sees the episode's frames so far (`t + 1` of them, row-major) and returns
/// the torque to hold over period `t`; the environment clamps it and the applied torque is
/// recorded. This is the one recorder for random, ε-greedy and greedy test episodes.
pub fn record_episode(
    env: &mut dyn Env,
    steps: usize,
    mut policy: impl FnMut(usize, &[f32]) -> Result<Vec<f64>>,
) -> Result<Episode> {
    env.reset(&vec![0.0; env.state_dim()])?;
    let n_u = env.n_controls();
    let mut episode = Episode {
        frames: env.render(),
        states: env.state().to_vec(),
        controls: Vec::with_capacity((steps + 1) * n_u),
    };
    for t in 0..steps {
        let u = policy(t, &episode.frames)?;
        let applied = env.step(&u)?;
        episode.controls.extend_from_slice(&applied);
        episode.states.extend_from_slice(env.state());
        episode.frames.extend(env.render());
    }
    episode.controls.extend(std::iter::repeat_n(0.0, n_u));
    Ok(episode)
}

/// `episodes` episodes of `steps` periods under uniform random torques within the limits, a
/// fresh draw per joint and period (trial 0 of Algorithm 1; §7, §8).
pub fn collect_random<R: Rng + ?Sized>(
    env: &mut dyn Env,
    episodes: usize,
    steps: usize,
    rng: &mut R,
) -> Result<Vec<Episode>> {
    collect_random_held(env, episodes, steps, 1, rng)
}

/// Like [`collect_random`], but each random torque is held for `hold` periods before the next
/// draw. White noise pumps little energy into a pendulum under gravity; a torque held for a few
/// periods swings it far higher (DESIGN §8: 75–92° of reach with a fresh draw per period,
/// 134–180° when held for 3). `hold = 1` draws exactly as [`collect_random`].
pub fn collect_random_held<R: Rng + ?Sized>(
    env: &mut dyn Env,
    episodes: usize,
    steps: usize,
    hold: usize,
    rng: &mut R,
) -> Result<Vec<Episode>> {
    if hold == 0 {
        return Err(Error::invalid("hold must be at least 1 period, got 0"));
    }
    let limits = env.torque_limits().to_vec();
    (0..episodes)
        .map(|_| {
            let mut held: Vec<f64> = Vec::new();
            record_episode(env, steps, |t, _| {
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
    episode_starts: Vec<usize>,
}

impl Dataset {
    /// An empty dataset for frames of `env` (validated).
    pub fn new(env: EnvConfig, preset: Option<Preset>, seed: u64) -> Result<Self> {
        env.validate()?;
        Ok(Dataset {
            meta: DatasetMeta {
                format_version: DATASET_FORMAT_VERSION,
                preset,
                env,
                seed,
            },
            frames: Vec::new(),
            states: Vec::new(),
            controls: Vec::new(),
            episode_starts: Vec::new(),
        })
    }

    /// The metadata written to `meta.json`.
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// Pixels per frame, `side²`.
    pub fn frame_len(&self) -> usize {
        self.meta.env.image_side * self.meta.env.image_side
    }

    /// Side of the square frames.
    pub fn image_side(&self) -> usize {
        self.meta.env.image_side
    }

    /// Torque inputs per row.
    pub fn n_controls(&self) -> usize {
        self.meta.env.links
    }

    /// Values of the true state per row.
    pub fn state_dim(&self) -> usize {
        self.meta.env.state_dim()
    }

    /// Number of frames (rows).
    pub fn len(&self) -> usize {
        self.frames.len() / self.frame_len()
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

    /// All true states, `len × 2·links`.
    pub fn states(&self) -> &[f64] {
        &self.states
    }

    /// First row of each episode.
    pub fn episode_starts(&self) -> &[usize] {
        &self.episode_starts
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
        let n = episode.frames.len() / self.frame_len();
        let consistent = n > 0
            && episode.frames.len() == n * self.frame_len()
            && episode.states.len() == n * self.state_dim()
            && episode.controls.len() == n * self.n_controls();
        if !consistent {
            return Err(Error::invalid(format!(
                "episode of {} frame values, {} state values and {} control values does not \
                 match frames of {} pixels, states of {} and {} control(s) per row",
                episode.frames.len(),
                episode.states.len(),
                episode.controls.len(),
                self.frame_len(),
                self.state_dim(),
                self.n_controls()
            )));
        }
        self.episode_starts.push(self.len());
        self.frames.extend_from_slice(&episode.frames);
        self.states.extend_from_slice(&episode.states);
        self.controls.extend_from_slice(&episode.controls);
        Ok(())
    }

    /// Appends several episodes.
    pub fn extend(&mut self, episodes: impl IntoIterator<Item = Episode>) -> Result<()> {
        episodes.into_iter().try_for_each(|e| self.push_episode(e))
    }

    /// Appends every episode of `other`, which must have frames of the same environment.
    pub fn append(&mut self, other: &Dataset) -> Result<()> {
        if other.meta.env != self.meta.env {
            return Err(Error::invalid(
                "cannot append a dataset of a different environment configuration",
            ));
        }
        let offset = self.len();
        self.episode_starts
            .extend(other.episode_starts.iter().map(|s| s + offset));
        self.frames.extend_from_slice(&other.frames);
        self.states.extend_from_slice(&other.states);
        self.controls.extend_from_slice(&other.controls);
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
        meta.env
            .validate()
            .map_err(|e| corrupt(&meta_path, e.to_string()))?;
        let mut dataset = Dataset::new(meta.env.clone(), meta.preset, meta.seed)?;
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
        dataset.episode_starts = starts.data.iter().map(|&s| s as usize).collect();
        Ok(dataset)
    }
}
