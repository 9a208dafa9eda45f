//! The layout of the predictor's input, written down once.
//!
//! The predictor reads one row `[z_{t−1}, z_t, u_t/u_max]` (paper eq. 3c), or
//! `[z_{t−1}, z_t, u_{t−1}/u_max, u_t/u_max]` when it also reads the previous torque
//! ([`DdmConfig::previous_torque`](super::DdmConfig::previous_torque)). The model's own
//! prediction, the training batches, the training loss and its gradient, and the NMPC model
//! and its adjoint all build such rows or read gradients laid out like them; they all take the
//! positions from [`PredictorInput`], so the order cannot drift apart between them.

use std::ops::Range;

use crate::{Error, Result};

/// Where each block of the predictor's input row sits, for `n_z` features and `n_u` torques.
///
/// The row is `z_prev` (`n_z`), `z_now` (`n_z`), then the *control block*: `u_prev` (`n_u`,
/// only with the previous torque) and `u` (`n_u`). The type holds positions only, not the
/// scaling by `u_max`: the `f32` model divides each torque by its limit, the `f64` NMPC model
/// multiplies by the reciprocal, and each keeps its own arithmetic so that results stay
/// bit-for-bit what they are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PredictorInput {
    n_z: usize,
    n_u: usize,
    previous_torque: bool,
    /// Whether the network's output is the change from the constant-velocity guess
    /// `2 z_t − z_{t−1}` rather than `ẑ_{t+1}` itself (not part of the row; every pass that
    /// reads the row adds the guess to what the network gives, and its adjoint).
    change: bool,
}

impl PredictorInput {
    /// The layout for `n_z` features and `n_u` torques, with `u_prev` when `previous_torque`.
    pub fn new(n_z: usize, n_u: usize, previous_torque: bool) -> Self {
        PredictorInput {
            n_z,
            n_u,
            previous_torque,
            change: false,
        }
    }

    /// The same layout for a network that predicts the change from the constant-velocity
    /// guess when `change` ([`DdmConfig::predict_change`](super::DdmConfig::predict_change)).
    pub fn predicting_change(self, change: bool) -> Self {
        PredictorInput { change, ..self }
    }

    /// Whether the network predicts the change from `2 z_t − z_{t−1}`.
    #[inline]
    pub fn predicts_change(&self) -> bool {
        self.change
    }

    /// Turns the network's output into `ẑ_{t+1}`: adds `2 z_t − z_{t−1}` to `out` where the
    /// network predicts the change, leaves it otherwise.
    #[inline]
    pub fn add_guess<T>(&self, z_prev: &[T], z_now: &[T], out: &mut [T])
    where
        T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::AddAssign,
    {
        if self.change {
            for ((o, &p), &n) in out.iter_mut().zip(z_prev).zip(z_now) {
                *o += n + n - p;
            }
        }
    }

    /// The guess's share of the adjoint: with `g_next = ∂/∂ẑ_{t+1}`, adds `2 g_next` to
    /// `g_now` and `−g_next` to `g_prev` where the network predicts the change.
    #[inline]
    pub fn add_guess_adjoint<T>(&self, g_next: &[T], g_prev: &mut [T], g_now: &mut [T])
    where
        T: Copy + std::ops::Add<Output = T> + std::ops::SubAssign + std::ops::AddAssign,
    {
        if self.change {
            for ((&g, p), n) in g_next.iter().zip(g_prev.iter_mut()).zip(g_now.iter_mut()) {
                *n += g + g;
                *p -= g;
            }
        }
    }

    /// The layout of a predictor with `n_in` inputs and `n_z` outputs for `n_u` torques:
    /// `2·n_z + n_u` inputs are the paper's `[z_prev, z_now, u]`, `2·n_z + 2·n_u` are
    /// `[z_prev, z_now, u_prev, u]`. Fails on any other width, and on `n_u = 0`, for which
    /// the two cannot be told apart.
    pub(crate) fn from_widths(n_in: usize, n_z: usize, n_u: usize) -> Result<Self> {
        if n_u == 0 {
            return Err(Error::invalid(
                "a predictor needs at least one torque input, got 0",
            ));
        }
        for previous_torque in [false, true] {
            let layout = PredictorInput::new(n_z, n_u, previous_torque);
            if layout.width() == n_in {
                return Ok(layout);
            }
        }
        Err(Error::invalid(format!(
            "a predictor with {n_z} output feature(s) and {n_u} torque(s) needs {} inputs \
             (z_prev, z_now, u) or {} (z_prev, z_now, u_prev, u), got {n_in}",
            PredictorInput::new(n_z, n_u, false).width(),
            PredictorInput::new(n_z, n_u, true).width(),
        )))
    }

    /// Dimension of a feature z.
    #[inline]
    pub fn n_z(&self) -> usize {
        self.n_z
    }

    /// Number of torques.
    #[inline]
    pub fn n_u(&self) -> usize {
        self.n_u
    }

    /// Whether the row holds the previous torque `u_prev` before `u`.
    #[inline]
    pub fn uses_previous_torque(&self) -> bool {
        self.previous_torque
    }

    /// Width of the control block: `n_u`, or `2·n_u` with the previous torque.
    #[inline]
    pub(crate) fn control_width(&self) -> usize {
        if self.previous_torque {
            2 * self.n_u
        } else {
            self.n_u
        }
    }

    /// Width of the whole row, the predictor's input width.
    #[inline]
    pub fn width(&self) -> usize {
        2 * self.n_z + self.control_width()
    }

    /// Where `z_{t−1}` sits in a row.
    #[inline]
    pub fn z_prev(&self) -> Range<usize> {
        0..self.n_z
    }

    /// Where `z_t` sits in a row.
    #[inline]
    pub fn z_now(&self) -> Range<usize> {
        self.n_z..2 * self.n_z
    }

    /// Where `u_{t−1}` sits in a row; empty without the previous torque.
    #[inline]
    pub fn u_prev(&self) -> Range<usize> {
        self.controls().start..self.u().start
    }

    /// Where `u_t` sits in a row: the last `n_u` entries.
    #[inline]
    pub fn u(&self) -> Range<usize> {
        self.width() - self.n_u..self.width()
    }

    /// Where the control block (`u_prev` if taken, then `u`) sits in a row.
    #[inline]
    fn controls(&self) -> Range<usize> {
        2 * self.n_z..self.width()
    }

    /// Appends the control block of one row to `out`: `u_prev` (only with the previous
    /// torque; ignored otherwise) then `u`, each of `n_u` values, already scaled.
    ///
    /// Separate from [`PredictorInput::write`] because training stores control blocks apart
    /// from the features, which exist only once the encoder has run.
    pub(crate) fn extend_controls<T: Copy>(&self, u_prev: &[T], u: &[T], out: &mut Vec<T>) {
        debug_assert_eq!(u.len(), self.n_u);
        if self.previous_torque {
            debug_assert_eq!(u_prev.len(), self.n_u);
            out.extend_from_slice(u_prev);
        }
        out.extend_from_slice(u);
    }

    /// Writes one row: `z_prev`, `z_now` and a control block as [`PredictorInput::extend_controls`]
    /// lays it out, into `out` of [`PredictorInput::width`] values.
    ///
    /// # Panics
    /// If a slice's length is not the layout's: a row of the wrong shape would feed the
    /// predictor garbage.
    pub fn write<T: Copy>(&self, z_prev: &[T], z_now: &[T], controls: &[T], out: &mut [T]) {
        assert_eq!(out.len(), self.width(), "predictor input: row width");
        out[self.z_prev()].copy_from_slice(z_prev);
        out[self.z_now()].copy_from_slice(z_now);
        out[self.controls()].copy_from_slice(controls);
    }
}

#[cfg(test)]
mod tests {
    use super::PredictorInput;

    #[test]
    fn the_blocks_tile_the_row_in_order() {
        for previous_torque in [false, true] {
            let layout = PredictorInput::new(3, 2, previous_torque);
            let blocks = [layout.z_prev(), layout.z_now(), layout.u_prev(), layout.u()];
            let mut at = 0;
            for block in blocks {
                assert_eq!(block.start, at);
                at = block.end;
            }
            assert_eq!(at, layout.width());
            assert_eq!(layout.u_prev().len(), if previous_torque { 2 } else { 0 });
        }
    }

    #[test]
    fn write_puts_each_value_where_the_ranges_say() {
        for previous_torque in [false, true] {
            let layout = PredictorInput::new(2, 1, previous_torque);
            let mut controls = Vec::new();
            layout.extend_controls(&[5], &[6], &mut controls);
            assert_eq!(controls.len(), layout.control_width());
            let mut row = vec![0; layout.width()];
            layout.write(&[1, 2], &[3, 4], &controls, &mut row);
            assert_eq!(row[layout.z_prev()], [1, 2]);
            assert_eq!(row[layout.z_now()], [3, 4]);
            assert_eq!(row[layout.u()], [6]);
            let u_prev: &[i32] = if previous_torque { &[5] } else { &[] };
            assert_eq!(&row[layout.u_prev()], u_prev);
        }
    }

    #[test]
    fn from_widths_reads_the_layout_or_names_both_widths() {
        let paper = PredictorInput::from_widths(5, 2, 1).unwrap();
        assert_eq!(paper, PredictorInput::new(2, 1, false));
        assert!(PredictorInput::from_widths(6, 2, 1)
            .unwrap()
            .uses_previous_torque());
        assert_eq!(
            PredictorInput::from_widths(7, 2, 1)
                .unwrap_err()
                .to_string(),
            "a predictor with 2 output feature(s) and 1 torque(s) needs 5 inputs \
             (z_prev, z_now, u) or 6 (z_prev, z_now, u_prev, u), got 7"
        );
        assert!(PredictorInput::from_widths(4, 2, 0).is_err());
    }
}
