//! Several latent models planned on together: an ensemble whose feature is every member's
//! feature side by side.

use super::LatentModel;
use crate::{Error, Result};

/// Members that each read their own slice of one long feature and write their own slice of
/// the output, all driven by the same torques.
///
/// **Why side by side.** Members trained from different initialisations have features of
/// their own: member 2's seventh feature means nothing to member 1. Laid end to end they make
/// one feature whose squared distance to the members' targets, end to end too, is the sum of
/// the members' distances, so the NMPC problem of eq. 7 on the ensemble is the sum of every
/// member's problem over one shared torque sequence, and its gradient the sum of theirs. A
/// plan then has to look good to every member, not to the one whose errors it happens to
/// exploit: PETS's mean over an ensemble's costs (Chua et al. 2018), for models that do not
/// share a feature space. With one member it is that member, bit for bit.
///
/// A member's output has its own width: the predictors' are their features (`n_z` each),
/// the reward heads' one value each (see [`Ensemble::with_outputs`]).
///
/// ## Reference
/// Design §6; Chua et al. (2018), "Deep reinforcement learning in a handful of trials using
/// probabilistic dynamics models", §4.
#[derive(Clone)]
pub struct Ensemble<M: LatentModel> {
    members: Vec<M>,
    /// Where each member's input slice starts in the long feature, and the total at the end.
    inputs: Vec<usize>,
    /// Where each member's output slice starts, and the total at the end.
    outputs: Vec<usize>,
}

/// One tape per member.
#[derive(Clone)]
pub struct EnsembleTape<T> {
    members: Vec<T>,
}

impl<M: LatentModel> Ensemble<M> {
    /// Predictors side by side: each member's output is its next feature.
    pub fn new(members: Vec<M>) -> Result<Self> {
        let widths: Vec<usize> = members.iter().map(M::n_z).collect();
        Self::with_outputs(members, &widths)
    }

    /// Members whose outputs have the widths `outputs` (one per member), e.g. reward heads,
    /// one value each. All must take the same number of torques.
    pub fn with_outputs(members: Vec<M>, outputs: &[usize]) -> Result<Self> {
        let Some(first) = members.first() else {
            return Err(Error::invalid("an ensemble needs at least one member"));
        };
        if outputs.len() != members.len() {
            return Err(Error::invalid(format!(
                "{} member(s) but {} output width(s)",
                members.len(),
                outputs.len()
            )));
        }
        let n_u = first.n_u();
        if let Some(other) = members.iter().find(|m| m.n_u() != n_u) {
            return Err(Error::invalid(format!(
                "ensemble members take {n_u} and {} torque(s)",
                other.n_u()
            )));
        }
        Ok(Ensemble {
            inputs: starts(members.iter().map(M::n_z)),
            outputs: starts(outputs.iter().copied()),
            members,
        })
    }
}

/// `[0, w_0, w_0 + w_1, …]`: where each slice starts, and the total last.
fn starts(widths: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut at = vec![0];
    for w in widths {
        at.push(at[at.len() - 1] + w);
    }
    at
}

impl<M: LatentModel> LatentModel for Ensemble<M> {
    type Tape = EnsembleTape<M::Tape>;

    fn n_z(&self) -> usize {
        self.inputs.last().copied().unwrap_or(0)
    }

    fn n_u(&self) -> usize {
        self.members.first().map_or(0, M::n_u)
    }

    fn new_tape(&self) -> Self::Tape {
        EnsembleTape {
            members: self.members.iter().map(M::new_tape).collect(),
        }
    }

    fn step(
        &mut self,
        z_prev: &[f64],
        z_now: &[f64],
        u_prev: &[f64],
        u: &[f64],
        z_next: &mut [f64],
        tape: &mut Self::Tape,
    ) -> Result<()> {
        for (j, (member, tape)) in self.members.iter_mut().zip(&mut tape.members).enumerate() {
            let (i, o) = (
                self.inputs[j]..self.inputs[j + 1],
                self.outputs[j]..self.outputs[j + 1],
            );
            member.step(
                &z_prev[i.clone()],
                &z_now[i],
                u_prev,
                u,
                &mut z_next[o],
                tape,
            )?;
        }
        Ok(())
    }

    fn step_vjp(
        &mut self,
        tape: &Self::Tape,
        g_next: &[f64],
        g_prev: &mut [f64],
        g_now: &mut [f64],
        g_u_prev: &mut [f64],
        g_u: &mut [f64],
    ) {
        for (j, (member, tape)) in self.members.iter_mut().zip(&tape.members).enumerate() {
            let (i, o) = (
                self.inputs[j]..self.inputs[j + 1],
                self.outputs[j]..self.outputs[j + 1],
            );
            member.step_vjp(
                tape,
                &g_next[o],
                &mut g_prev[i.clone()],
                &mut g_now[i],
                g_u_prev,
                g_u,
            );
        }
    }
}
