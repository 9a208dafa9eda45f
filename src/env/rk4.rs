//! Classical fixed-step Runge–Kutta of order 4.

/// One RK4 step of `h` seconds for `ẋ = f(x)`.
///
/// Fixed-step RK4 keeps a simulation exactly repeatable. The single-link presets use 40
/// sub-steps per 0.2 s period (h = 5 ms): with 10, a fast frictionless swing under gravity
/// drifts ~1e-5 in energy over 100 s, with 40 it stays below 1e-6 (`tests/suite/env.rs`). The two-link
/// arm, whose outer link turns faster, uses 80 (h = 2.5 ms). Either costs a few µs per period.
pub fn rk4_step<const N: usize>(
    f: impl Fn(&[f64; N]) -> [f64; N],
    x: &[f64; N],
    h: f64,
) -> [f64; N] {
    let shifted = |base: &[f64; N], k: &[f64; N], s: f64| -> [f64; N] {
        let mut out = *base;
        for (o, k) in out.iter_mut().zip(k) {
            *o += s * k;
        }
        out
    };
    let k1 = f(x);
    let k2 = f(&shifted(x, &k1, h / 2.0));
    let k3 = f(&shifted(x, &k2, h / 2.0));
    let k4 = f(&shifted(x, &k3, h));
    let mut out = *x;
    for i in 0..N {
        out[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}
