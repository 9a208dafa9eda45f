//! A system p2t has never heard of, learned from pixels by the same loop as its pendulums.
//!
//! A cart on a rail with friction must be pushed to a marked spot. It is written here against
//! p2t's public API only, as a user would write their own simulator or wrap a rig: implement
//! [`Env`] (a spec, `reset`, `step`, `render`, `target_frame`), hand it to
//! [`p2t::learn::learn`], and read the run folder. It is not a chain of links, has no angles,
//! starts each episode wherever its seeded stream puts it, and is scored by its own measure:
//! the cart's mean distance to the mark over a test episode's last 10 steps.
//!
//! ```sh
//! cargo run --release --example custom_system                    # 5 trials, seed 1
//! cargo run --release --example custom_system -- --seed 3 --out runs/cart-3
//! cargo run --release --example custom_system -- --out runs/cart-3 --trials 8   # continue it
//! ```
//!
//! Running it again on the same `--out` folder continues the run after its last completed
//! trial (after a crash or `kill -9` as well) and ends with the numbers of an uninterrupted run.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use rand::{Rng, RngCore};

use p2t::env::{rk4_step, Env, Measure, Step, SystemSpec};
use p2t::learn::learn;
use p2t::progress::{ProgressDisplay, RunProgress};
use p2t::runs::{summary_table, OpenedRun, RunFolder};
use p2t::settings::LearnConfig;

/// Frame side in pixels.
const SIDE: usize = 40;
/// The rail's ends, metres from its centre: the cart stops dead against them.
const RAIL_END: f64 = 1.2;
/// Where the mark is, metres from the rail's centre.
const MARK: f64 = 0.5;

/// A 1 kg cart on a rail: `m ẍ = u − b ẋ − μ tanh(ẋ / 0.05)` (viscous and smoothed Coulomb
/// friction), pushed by a force of at most ±2 N held over each 0.2 s period.
#[derive(Clone)]
struct Cart {
    spec: SystemSpec,
    /// Position (m) and velocity (m/s).
    state: [f64; 2],
}

impl Cart {
    fn new() -> Self {
        let mut params = toml::Table::new();
        params.insert("mass_kg".into(), 1.0.into());
        params.insert("viscous_friction".into(), 1.0.into());
        params.insert("coulomb_friction_n".into(), 0.2.into());
        params.insert("mark_m".into(), MARK.into());
        Cart {
            spec: SystemSpec {
                name: "cart".into(),
                maker: "examples/custom_system.rs".into(),
                n_controls: 1,
                u_max: vec![2.0],
                dt: 0.2,
                steps_per_decision: 1,
                image_side: SIDE,
                measure: Measure::FinalCost {
                    name: "distance_m".into(),
                    success_below: 0.05,
                },
                // Its camera shows the cart plainly: no blur.
                frame_blur: 0.0,
                params,
            },
            state: [0.0; 2],
        }
    }

    fn derivative(x: &[f64; 2], force: f64) -> [f64; 2] {
        let friction = 1.0 * x[1] + 0.2 * (x[1] / 0.05).tanh();
        [x[1], force - friction]
    }

    /// The picture: a dim rail, a tick under the mark, and the cart as a white block whose
    /// edges are anti-aliased, so that frames change smoothly with its position.
    fn draw(position: f64) -> Vec<f32> {
        let mut frame = vec![0.0f32; SIDE * SIDE];
        let px = |x: f64| SIDE as f64 / 2.0 + x * 13.0;
        for col in 0..SIDE {
            frame[26 * SIDE + col] = 0.3;
        }
        let tick = px(MARK).floor() as usize;
        for row in 28..32 {
            frame[row * SIDE + tick] = 0.5;
        }
        let (left, right) = (px(position) - 3.0, px(position) + 3.0);
        for col in 0..SIDE {
            let covered = (right.min(col as f64 + 1.0) - left.max(col as f64)).clamp(0.0, 1.0);
            for row in 18..26 {
                frame[row * SIDE + col] = covered as f32;
            }
        }
        frame
    }
}

impl Env for Cart {
    fn spec(&self) -> &SystemSpec {
        &self.spec
    }

    /// Each episode starts at rest somewhere on the rail, drawn from the episode's stream.
    fn reset(&mut self, rng: &mut dyn RngCore) -> p2t::Result<()> {
        self.state = [rng.random_range(-1.0..=1.0), 0.0];
        Ok(())
    }

    fn step(&mut self, inputs: &[f64]) -> p2t::Result<Step> {
        let force = match inputs {
            [u] if u.is_finite() => u.clamp(-2.0, 2.0),
            _ => {
                return Err(p2t::Error::invalid(format!(
                    "a cart takes one finite force, got {inputs:?}"
                )))
            }
        };
        let h = self.spec.dt / 20.0;
        for _ in 0..20 {
            self.state = rk4_step(|x| Cart::derivative(x, force), &self.state, h);
            if self.state[0].abs() > RAIL_END {
                self.state = [self.state[0].clamp(-RAIL_END, RAIL_END), 0.0];
            }
        }
        Ok(Step::new(vec![force], -(self.state[0] - MARK).abs()))
    }

    fn render(&self) -> Vec<f32> {
        Cart::draw(self.state[0])
    }

    fn target_frame(&self) -> Option<Vec<f32>> {
        Some(Cart::draw(MARK))
    }

    /// Recorded for the run's test CSVs, never seen by the learner.
    fn state(&self) -> Option<&[f64]> {
        Some(&self.state)
    }

    /// A simulated cart can be copied, so a trial's ε-greedy episodes run side by side.
    fn replica(&self) -> Option<Box<dyn Env>> {
        Some(Box::new(self.clone()))
    }
}

/// Command-line options: `--out DIR`, `--seed N`, `--trials N`, `--tiny`.
struct Options {
    out: PathBuf,
    seed: u64,
    trials: Option<usize>,
    tiny: bool,
}

fn options() -> Result<Options> {
    let mut o = Options {
        out: PathBuf::new(),
        seed: 1,
        trials: None,
        tiny: false,
    };
    let mut out = None;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = |name: &str| args.next().with_context(|| format!("{name} needs a value"));
        match arg.as_str() {
            "--out" => out = Some(PathBuf::from(value("--out")?)),
            "--seed" => o.seed = value("--seed")?.parse().context("--seed")?,
            "--trials" => o.trials = Some(value("--trials")?.parse().context("--trials")?),
            "--tiny" => o.tiny = true,
            "--help" | "-h" => {
                println!("custom_system [--out DIR] [--seed N] [--trials N] [--tiny]");
                std::process::exit(0);
            }
            other => bail!("unknown option '{other}' (try --help)"),
        }
    }
    o.out = out.unwrap_or_else(|| PathBuf::from(format!("runs/cart-seed{}", o.seed)));
    Ok(o)
}

/// The learner's settings for the cart: the defaults, three test episodes from random starts
/// per trial, five trials. `--tiny` shrinks every budget for the test suite.
fn config(spec: SystemSpec, o: &Options) -> Result<LearnConfig> {
    let mut config = LearnConfig::for_system(spec);
    config.seed = o.seed;
    config.trials = 5;
    config.test_episodes = 3;
    if o.tiny {
        config.trials = 2;
        config.episodes_per_trial = 2;
        config.episode_steps = 15;
        config.test_steps = 15;
        config.test_episodes = 2;
        config.ddm.pca_dim = 8;
        config.train.max_steps = 60;
        config.train.eval_every = 20;
        config.train.init_probe_steps = 20;
    }
    if let Some(trials) = o.trials {
        config.trials = trials;
    }
    config.validate()?;
    Ok(config)
}

fn main() -> Result<()> {
    let o = options()?;
    let mut cart = Cart::new();
    // The same arguments on a folder holding their run continue it (p2t's one rule).
    let OpenedRun {
        folder,
        config,
        continued,
    } = RunFolder::open_or_continue(&o.out, config(cart.spec().clone(), &o)?, o.trials.is_some())?;
    let verb = if continued { "continuing" } else { "learning" };
    eprintln!(
        "custom_system: {verb} {} seed {} -> {}",
        cart.spec(),
        config.seed,
        o.out.display()
    );
    let summary = learn(
        &config,
        &folder,
        &mut cart,
        &mut RunProgress::new(format!("seed {}", config.seed), ProgressDisplay::auto()),
    )
    .with_context(|| format!("run {}", o.out.display()))?;
    println!(
        "{}; results in {}",
        summary_table(&summary),
        o.out.display()
    );
    Ok(())
}
