//! A simulated trajectory and its CSV form, `t,q1[,q2],w1[,w2],u1[,u2]` for an arm and
//! `t,q1,w1,x,v,u1` for a cart-pole.

use std::fmt::Write as _;
use std::path::Path;

use super::csv::parse_rows;
use crate::env::Env;
use crate::{Error, Result};

/// True states at every period boundary and the torques applied from each.
///
/// `states[i]` is the state at `t = i·dt`; `controls[i]` the (clamped) torque applied from
/// then on, zero on the last row, so both have one row per period boundary.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub links: usize,
    /// Whether the links ride on a cart: each state then ends with the cart's position and
    /// velocity, after the links' angles and rates.
    pub cart: bool,
    pub dt: f64,
    pub states: Vec<Vec<f64>>,
    pub controls: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Runs `env` from `init` under `controls` (one row per period). Needs a system with a
    /// settable state.
    pub fn simulate(env: &mut dyn Env, init: &[f64], controls: &[Vec<f64>]) -> Result<Self> {
        env.set_state(init)?;
        let mut trajectory = Trajectory::starting_at(env);
        for u in controls {
            trajectory.record_step(env, u)?;
        }
        Ok(trajectory)
    }

    /// A trajectory holding only `env`'s current state.
    pub(crate) fn starting_at(env: &dyn Env) -> Self {
        Trajectory {
            links: env.n_controls(),
            cart: has_cart(env.n_controls(), env.state_dim()),
            dt: env.dt(),
            states: vec![env.state().unwrap_or_default().to_vec()],
            controls: vec![vec![0.0; env.n_controls()]],
        }
    }

    /// Applies `u` to `env` and records the applied torque and the resulting state; returns
    /// the period's reward.
    pub(crate) fn record_step(&mut self, env: &mut dyn Env, u: &[f64]) -> Result<f64> {
        let step = env.step(u)?;
        if let Some(last) = self.controls.last_mut() {
            *last = step.applied;
        }
        self.states.push(env.state().unwrap_or_default().to_vec());
        self.controls.push(vec![0.0; self.links]);
        Ok(step.reward)
    }

    /// Number of control periods.
    pub fn steps(&self) -> usize {
        self.states.len().saturating_sub(1)
    }

    /// Absolute link angles at row `i` (for two links: `q1`, `q1 + q2`).
    pub fn absolute_angles(&self, i: usize) -> Vec<f64> {
        let s = &self.states[i];
        let mut acc = 0.0;
        (0..self.links)
            .map(|k| {
                acc += s[k];
                acc
            })
            .collect()
    }

    /// The cart's position at row `i`, metres from the mark (0 without a cart).
    pub fn cart_position(&self, i: usize) -> f64 {
        if self.cart {
            self.states[i][2 * self.links]
        } else {
            0.0
        }
    }

    /// The CSV header for `links` links, on a cart or not.
    pub fn header(links: usize, cart: bool) -> String {
        let names = |p: &'static str| (1..=links).map(move |k| format!("{p}{k}"));
        let cart_columns = if cart { vec!["x", "v"] } else { vec![] };
        std::iter::once("t".to_string())
            .chain(names("q"))
            .chain(names("w"))
            .chain(cart_columns.into_iter().map(String::from))
            .chain(names("u"))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The CSV text: the header, then one row per period boundary.
    pub fn to_csv(&self) -> String {
        let mut out = Trajectory::header(self.links, self.cart);
        out.push('\n');
        for (i, (s, u)) in self.states.iter().zip(&self.controls).enumerate() {
            let _ = write!(out, "{}", round_time(i as f64 * self.dt));
            for v in s.iter().chain(u) {
                let _ = write!(out, ",{v}");
            }
            out.push('\n');
        }
        out
    }

    /// Writes the CSV form to `path`.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_csv()).map_err(|e| Error::io(path, e))
    }

    /// Reads a CSV written by [`Trajectory::write_csv`] (or `p2t simulate`); the header decides
    /// the number of links and whether they ride on a cart.
    pub fn read_csv(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let header = text.lines().next().unwrap_or("").trim();
        const LAYOUTS: [(usize, bool); 3] = [(1, false), (2, false), (1, true)];
        let (links, cart) = LAYOUTS
            .into_iter()
            .find(|&(l, c)| Trajectory::header(l, c) == header)
            .ok_or_else(|| {
                let known: Vec<String> = LAYOUTS
                    .iter()
                    .map(|&(l, c)| format!("'{}'", Trajectory::header(l, c)))
                    .collect();
                let (last, rest) = known.split_last().expect("three layouts");
                Error::Parse {
                    path: path.to_path_buf(),
                    line: 1,
                    message: format!(
                        "expected the header {} or {last}, found '{header}'",
                        rest.join(", ")
                    ),
                }
            })?;
        let width = state_width(links, cart);
        let rows = parse_rows(path, &text, 1 + width + links)?;
        if rows.is_empty() {
            return Err(Error::Parse {
                path: path.to_path_buf(),
                line: 2,
                message: "no rows after the header".into(),
            });
        }
        let dt = if rows.len() > 1 {
            rows[1][0] - rows[0][0]
        } else {
            0.0
        };
        Ok(Trajectory {
            links,
            cart,
            dt,
            states: rows.iter().map(|r| r[1..1 + width].to_vec()).collect(),
            controls: rows.iter().map(|r| r[1 + width..].to_vec()).collect(),
        })
    }
}

/// Whether a preset's state of `state_dim` values for `links` links holds a cart's two values
/// after the links' (design §2).
pub fn has_cart(links: usize, state_dim: usize) -> bool {
    state_dim == state_width(links, true)
}

/// Values in a preset's state row: an angle and a rate per link, and a cart's two.
fn state_width(links: usize, cart: bool) -> usize {
    2 * links + if cart { 2 } else { 0 }
}

/// Period boundaries are multiples of `dt`; rounding to nanoseconds hides `0.6000000000000001`.
fn round_time(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

/// An episode of any system as CSV: `t`, the true state's values `s1…` (where the system
/// reports one), the applied inputs `u1…` and the reward of the period that led to the row.
pub fn episode_csv(episode: &super::Episode, n_controls: usize, dt: f64) -> String {
    let rows = episode.len();
    let state_dim = episode.states.len() / rows.max(1);
    let mut out = String::from("t");
    for k in 1..=state_dim {
        let _ = write!(out, ",s{k}");
    }
    for k in 1..=n_controls {
        let _ = write!(out, ",u{k}");
    }
    out.push_str(",reward\n");
    for i in 0..rows {
        let _ = write!(out, "{}", round_time(i as f64 * dt));
        let state = &episode.states[i * state_dim..(i + 1) * state_dim];
        let controls = &episode.controls[i * n_controls..(i + 1) * n_controls];
        for v in state.iter().chain(controls) {
            let _ = write!(out, ",{v}");
        }
        let _ = writeln!(out, ",{}", episode.rewards[i]);
    }
    out
}
