//! # rotrack-smooth-savgol
//!
//! Savitzky-Golay smoothing (Savitzky & Golay 1964): a least-squares polynomial fit over a sliding
//! window, evaluated at one sample. ROTrack smooths the per-frame RMC parameters `(θz, tx, ty)` with
//! it, as the paper does.
//!
//! Two streaming forms, registered as smoother kind `savgol`:
//! - `mode = "causal"` (default): the fit over the trailing `window` samples, evaluated at the newest.
//!   No delay, but it overshoots (peak gain 1.19 for (5, 2), 1.32 for (7, 2)). While only `m < window`
//!   samples exist the degree is `min(order, m - 1)` over those `m` samples.
//! - `mode = "centred"`: the fit evaluated at the middle of the window, the classic filter. Its output
//!   lags the input by `(window - 1) / 2` samples ([`Smoother::delay`]): the value returned after
//!   pushing sample `n` is the smoothed value of sample `n - (window - 1) / 2`. During the first
//!   `window - 1` pushes it returns the fit over the samples so far evaluated at that lagged sample
//!   (sample 0 until the lag is reached). `window` must be odd.
//!
//! Config keys (defaults): `window = 7`, `order = 2`, `mode = "causal"`; `window` in 1 to
//! [`MAX_WINDOW`] (1001, odd for `centred`), `order` in 0 to [`MAX_ORDER`] (10) and below `window`.
//! The bounds keep the set-up bounded (the streaming filter keeps `window` weight vectors, about
//! `window²` numbers: 8 MB at 1001) and the least-squares fits well conditioned; the error names
//! the key, the value and the range. The batch functions take the same bounds.
//!
//! The batch function [`savgol_filter`] (and [`savgol_derivative`]) mirrors SciPy's
//! `scipy.signal.savgol_filter` for the `interp`, `mirror`, `nearest`, `constant` (zero) and `wrap`
//! edge modes, so that SciPy's vectors can be checked; [`savgol_coeffs`] and [`causal_weights`] give
//! the weights. The code is written from the least-squares definition, not ported.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use rotrack_core::registry::BuildContext;
use rotrack_core::{Error, Result, Smoother};

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registration.
pub fn link() {}

/// The longest window, samples.
pub const MAX_WINDOW: usize = 1001;

/// The highest polynomial order.
pub const MAX_ORDER: usize = 10;

/// Invalid Savitzky-Golay parameters or input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SavgolError {
    /// `window` is 0, above [`MAX_WINDOW`], or even where an odd one is needed.
    #[error(
        "`window` = {window} is out of range: must be {need} in [1, {}]",
        MAX_WINDOW
    )]
    Window {
        /// The window given.
        window: usize,
        /// What it must be (besides in range).
        need: &'static str,
    },
    /// `order` is not below `window`, or above [`MAX_ORDER`].
    #[error(
        "`order` = {order} is out of range: must be an integer in [0, {}] and below `window` ({window})",
        MAX_ORDER
    )]
    Order {
        /// The order given.
        order: usize,
        /// The window given.
        window: usize,
    },
    /// The signal is shorter than the edge mode needs.
    #[error("mode {mode:?} needs at least {need} samples, got {len}")]
    TooShort {
        /// The mode.
        mode: EdgeMode,
        /// Samples needed.
        need: usize,
        /// Samples given.
        len: usize,
    },
}

/// How [`savgol_filter`] treats the ends of the signal (SciPy's `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeMode {
    /// Fit a polynomial to the first / last `window` samples and evaluate it at the edge samples.
    Interp,
    /// Reflect about the edge sample, without repeating it (`c b | a b c`).
    Mirror,
    /// Repeat the edge sample.
    Nearest,
    /// Pad with zeros.
    Constant,
    /// Wrap around periodically.
    Wrap,
}

/// Weights `w` such that `Σ w_i y_i` is the `deriv`-th derivative at 0 of the degree-`order`
/// least-squares polynomial through `(offsets_i, y_i)`. Needs `order < offsets.len()` and distinct offsets.
///
/// The offsets are scaled into [-1, 1] before forming the normal equations, which keeps them well
/// conditioned for the window sizes smoothing uses.
pub fn lsq_weights(offsets: &[f64], order: usize, deriv: usize) -> Vec<f64> {
    let n = order + 1;
    if deriv > order {
        return vec![0.0; offsets.len()];
    }
    let scale = offsets.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
    let z: Vec<f64> = offsets.iter().map(|x| x / scale).collect();
    // Gram matrix G = Aᵀ A with A_ij = z_i^j; solve G c = e_deriv.
    let mut g = vec![vec![0.0; n + 1]; n];
    for &zi in &z {
        let mut pw = vec![1.0; 2 * n - 1];
        for k in 1..pw.len() {
            pw[k] = pw[k - 1] * zi;
        }
        for (r, row) in g.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().take(n).enumerate() {
                *v += pw[r + c];
            }
        }
    }
    g[deriv][n] = 1.0;
    let c = solve_augmented(g);
    let fact: f64 = (1..=deriv).map(|k| k as f64).product();
    let unscale = fact / scale.powi(deriv as i32);
    z.iter()
        .map(|&zi| {
            let mut p = 1.0;
            let mut s = 0.0;
            for cj in &c {
                s += cj * p;
                p *= zi;
            }
            s * unscale
        })
        .collect()
}

/// Gaussian elimination with partial pivoting on an `n x (n+1)` augmented matrix.
fn solve_augmented(mut a: Vec<Vec<f64>>) -> Vec<f64> {
    let n = a.len();
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap_or(col);
        a.swap(col, piv);
        let d = a[col][col];
        if d == 0.0 {
            continue; // singular: only when callers break the `order < points` contract
        }
        let pivot_row = a[col].clone();
        for (r, row) in a.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / d;
                if f != 0.0 {
                    for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                        *x -= f * p;
                    }
                }
            }
        }
    }
    (0..n)
        .map(|i| {
            if a[i][i] == 0.0 {
                0.0
            } else {
                a[i][n] / a[i][i]
            }
        })
        .collect()
}

fn check(window: usize, order: usize, odd: bool) -> std::result::Result<(), SavgolError> {
    if !(1..=MAX_WINDOW).contains(&window) || (odd && window.is_multiple_of(2)) {
        return Err(SavgolError::Window {
            window,
            need: if odd { "an odd integer" } else { "an integer" },
        });
    }
    if order >= window || order > MAX_ORDER {
        return Err(SavgolError::Order { order, window });
    }
    Ok(())
}

/// The centred smoothing weights of a window (SciPy's `savgol_coeffs(window, order)` with
/// `use='dot'`, oldest sample first). `window` must be odd.
pub fn savgol_coeffs(window: usize, order: usize) -> std::result::Result<Vec<f64>, SavgolError> {
    check(window, order, true)?;
    let h = (window / 2) as f64;
    let offsets: Vec<f64> = (0..window).map(|j| j as f64 - h).collect();
    Ok(lsq_weights(&offsets, order, 0))
}

/// The causal (end-point) weights over the trailing `window` samples, oldest first: the fit
/// evaluated at the newest sample.
pub fn causal_weights(window: usize, order: usize) -> std::result::Result<Vec<f64>, SavgolError> {
    check(window, order, false)?;
    Ok(end_weights(window, order))
}

fn end_weights(m: usize, order: usize) -> Vec<f64> {
    let offsets: Vec<f64> = (0..m).map(|j| j as f64 - (m - 1) as f64).collect();
    lsq_weights(&offsets, order.min(m - 1), 0)
}

/// Savitzky-Golay smoothing of a whole signal (derivative 0), like SciPy's `savgol_filter(x, window,
/// order, mode=...)`. `window` must be odd; [`EdgeMode::Interp`] needs `window <= x.len()`.
pub fn savgol_filter(
    x: &[f64],
    window: usize,
    order: usize,
    mode: EdgeMode,
) -> std::result::Result<Vec<f64>, SavgolError> {
    savgol_derivative(x, window, order, 0, mode)
}

/// The `deriv`-th derivative (sample spacing 1) of the Savitzky-Golay fit, like SciPy's
/// `savgol_filter(x, window, order, deriv=deriv, mode=...)`.
pub fn savgol_derivative(
    x: &[f64],
    window: usize,
    order: usize,
    deriv: usize,
    mode: EdgeMode,
) -> std::result::Result<Vec<f64>, SavgolError> {
    check(window, order, true)?;
    let n = x.len();
    let h = window / 2;
    let need = match mode {
        EdgeMode::Interp => window,
        EdgeMode::Mirror => h + 1,
        _ => 1,
    };
    if n < need {
        return Err(SavgolError::TooShort { mode, need, len: n });
    }
    let offsets: Vec<f64> = (0..window).map(|j| j as f64 - h as f64).collect();
    let w = lsq_weights(&offsets, order, deriv);
    let at = |i: isize| -> f64 {
        let last = n as isize - 1;
        if (0..=last).contains(&i) {
            return x[i as usize];
        }
        match mode {
            EdgeMode::Mirror => {
                x[if i < 0 {
                    (-i) as usize
                } else {
                    (2 * last - i) as usize
                }]
            }
            EdgeMode::Nearest => x[if i < 0 { 0 } else { n - 1 }],
            EdgeMode::Constant => 0.0,
            EdgeMode::Wrap => x[i.rem_euclid(n as isize) as usize],
            EdgeMode::Interp => 0.0, // edges are replaced below
        }
    };
    let mut out: Vec<f64> = (0..n as isize)
        .map(|i| {
            w.iter()
                .enumerate()
                .map(|(j, wj)| wj * at(i + j as isize - h as isize))
                .sum()
        })
        .collect();
    if mode == EdgeMode::Interp {
        // Fit the first / last `window` samples once per edge sample, evaluated at that sample.
        for i in 0..h.min(n) {
            let offs: Vec<f64> = (0..window).map(|j| j as f64 - i as f64).collect();
            out[i] = dot(&lsq_weights(&offs, order, deriv), &x[..window]);
            let k = n - 1 - i;
            let start = n - window;
            let offs: Vec<f64> = (0..window).map(|j| (start + j) as f64 - k as f64).collect();
            out[k] = dot(&lsq_weights(&offs, order, deriv), &x[start..]);
        }
    }
    Ok(out)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Which sample a streaming filter evaluates its fit at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StreamMode {
    /// At the newest sample (no delay).
    #[default]
    Causal,
    /// At the middle of the window (delay `(window - 1) / 2`).
    #[serde(alias = "centered")]
    Centred,
}

/// Config of the `savgol` smoother.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SavgolConfig {
    /// Window length in samples (default 7), 1 to [`MAX_WINDOW`] (1001), odd for `centred`.
    pub window: usize,
    /// Polynomial order (default 2), 0 to [`MAX_ORDER`] (10) and below `window`.
    pub order: usize,
    /// `causal` (default) or `centred`.
    pub mode: StreamMode,
}

impl Default for SavgolConfig {
    fn default() -> Self {
        SavgolConfig {
            window: 7,
            order: 2,
            mode: StreamMode::Causal,
        }
    }
}

/// A streaming Savitzky-Golay smoother over vector samples, each channel filtered alike.
///
/// Feeding samples with a different number of channels than before restarts the history.
#[derive(Debug, Clone)]
pub struct SavitzkyGolay {
    config: SavgolConfig,
    /// `warmup[m - 1]`: the weights while only `m < window` samples exist.
    warmup: Vec<Vec<f64>>,
    /// The weights once the window is full.
    full: Vec<f64>,
    /// Per channel, the last `window` samples, oldest first.
    history: Vec<VecDeque<f64>>,
}

impl SavitzkyGolay {
    /// A smoother with checked parameters.
    pub fn new(config: SavgolConfig) -> std::result::Result<Self, SavgolError> {
        let SavgolConfig {
            window,
            order,
            mode,
        } = config;
        check(window, order, mode == StreamMode::Centred)?;
        let h = (window - 1) / 2;
        let weights_for = |m: usize| match mode {
            StreamMode::Causal => end_weights(m, order),
            StreamMode::Centred => {
                // The sample `h` before the newest, or the oldest while fewer than `h + 1` exist.
                let target = (m - 1).saturating_sub(h);
                let offsets: Vec<f64> = (0..m).map(|j| j as f64 - target as f64).collect();
                lsq_weights(&offsets, order.min(m - 1), 0)
            }
        };
        let warmup = (1..window).map(weights_for).collect();
        let full = weights_for(window);
        Ok(SavitzkyGolay {
            config,
            warmup,
            full,
            history: Vec::new(),
        })
    }

    /// The parameters.
    pub fn config(&self) -> &SavgolConfig {
        &self.config
    }
}

impl Smoother for SavitzkyGolay {
    fn smooth(&mut self, sample: &[f64]) -> Vec<f64> {
        if self.history.len() != sample.len() {
            self.history = vec![VecDeque::with_capacity(self.config.window); sample.len()];
        }
        let window = self.config.window;
        self.history
            .iter_mut()
            .zip(sample)
            .map(|(hist, &v)| {
                if hist.len() == window {
                    hist.pop_front();
                }
                hist.push_back(v);
                let w = if hist.len() == window {
                    &self.full
                } else {
                    &self.warmup[hist.len() - 1]
                };
                hist.iter().zip(w).map(|(x, wi)| x * wi).sum()
            })
            .collect()
    }

    fn reset(&mut self) {
        self.history.clear();
    }

    fn delay(&self) -> usize {
        match self.config.mode {
            StreamMode::Causal => 0,
            StreamMode::Centred => (self.config.window - 1) / 2,
        }
    }

    /// The fits over the last window evaluated at each of the samples the centred output has not
    /// reached yet (the classic filter's end segment, as SciPy's `mode="interp"` treats it).
    fn flush(&mut self) -> Vec<Vec<f64>> {
        let n = self.history.first().map_or(0, VecDeque::len);
        let owed = self.delay().min(n);
        let order = self.config.order.min(n.saturating_sub(1));
        (n - owed..n)
            .map(|i| {
                let offsets: Vec<f64> = (0..n).map(|j| j as f64 - i as f64).collect();
                let w = lsq_weights(&offsets, order, 0);
                self.history
                    .iter()
                    .map(|hist| hist.iter().zip(&w).map(|(x, wi)| x * wi).sum())
                    .collect()
            })
            .collect()
    }
}

fn config_error(e: SavgolError) -> Error {
    Error::Config {
        role: String::new(),
        kind: String::new(),
        source_name: String::new(),
        message: e.to_string(),
    }
}

/// The window and order checks of [`SavitzkyGolay::new`], without computing any weights.
fn validate(config: &SavgolConfig) -> Result<()> {
    check(
        config.window,
        config.order,
        config.mode == StreamMode::Centred,
    )
    .map_err(config_error)
}

fn build(config: SavgolConfig, _ctx: &BuildContext) -> Result<Box<dyn Smoother>> {
    let s = SavitzkyGolay::new(config).map_err(config_error)?;
    Ok(Box::new(s))
}

/// The stated range of every numeric option of [`SavgolConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const SAVGOL_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::int("window", 1, MAX_WINDOW as i64),
    rotrack_core::options::Rule::int("order", 0, MAX_ORDER as i64),
];

rotrack_core::register_component! {
    role: dyn Smoother,
    kind: "savgol",
    summary: "Savitzky-Golay smoothing, causal (no delay) or centred (delay (window-1)/2)",
    config: SavgolConfig,
    ranges: SAVGOL_RANGES,
    validate: validate,
    build: build,
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: f64 = 1e-9;

    fn close(got: &[f64], want: &[f64], tol: f64) {
        assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g - w).abs() <= tol,
                "index {i}: {g} vs {w}\n got {got:?}\nwant {want:?}"
            );
        }
    }

    const X1: [f64; 9] = [2.0, 2.0, 5.0, 2.0, 1.0, 0.0, 1.0, 4.0, 9.0];
    const X3: [f64; 16] = [
        0.1, 0.19552, 0.664642, 0.683327, 1.032039, 0.897495, 1.073848, 0.763209, 0.775463,
        0.32738, 0.24112, -0.257746, -0.34252, -0.787766, -0.771576, -1.07753,
    ];

    // The README vectors are printed with 10 decimals: a 1e-9 tolerance is the rounding of the
    // reference (half a unit in the 10th place is 5e-11), so this is as tight as the data allows.
    #[test]
    fn batch_filter_matches_scipy_vectors() {
        close(
            &savgol_filter(&X1, 5, 2, EdgeMode::Interp).unwrap(),
            &[
                1.6571428571,
                3.1714285714,
                3.5428571429,
                2.8571428571,
                0.6571428571,
                0.1714285714,
                1.,
                4.,
                9.,
            ],
            TOL,
        );
        close(
            &savgol_filter(&X1, 5, 2, EdgeMode::Mirror).unwrap(),
            &[
                1.4857142857,
                3.0285714286,
                3.5428571429,
                2.8571428571,
                0.6571428571,
                0.1714285714,
                1.,
                5.0285714286,
                6.9428571429,
            ],
            TOL,
        );
        close(
            &savgol_filter(&X1, 5, 2, EdgeMode::Nearest).unwrap(),
            &[
                1.7428571429,
                3.0285714286,
                3.5428571429,
                2.8571428571,
                0.6571428571,
                0.1714285714,
                1.,
                4.6,
                7.9714285714,
            ],
            TOL,
        );
        close(
            &savgol_derivative(&X1, 5, 2, 1, EdgeMode::Interp).unwrap(),
            &[2.0857142857, 0.9428571429, -0.2, -0.8, -1., 0.4, 2., 4., 6.],
            TOL,
        );
        let x2: Vec<f64> = (0..10).map(|k| (k * k) as f64).collect();
        close(
            &savgol_filter(&x2, 5, 2, EdgeMode::Interp).unwrap(),
            &x2,
            TOL,
        );
        close(
            &savgol_filter(&x2, 7, 1, EdgeMode::Interp).unwrap(),
            &[-5., 1., 7., 13., 20., 29., 40., 52., 64., 76.],
            TOL,
        );
        let d: Vec<f64> = (0..10).map(|k| (2 * k) as f64).collect();
        close(
            &savgol_derivative(&x2, 5, 2, 1, EdgeMode::Interp).unwrap(),
            &d,
            TOL,
        );
        close(
            &savgol_filter(&X3, 7, 2, EdgeMode::Interp).unwrap(),
            &[
                0.0447128333,
                0.3286322143,
                0.5660251429,
                0.756891619,
                0.952724619,
                0.9703421429,
                0.9943929524,
                0.8365064762,
                0.697008619,
                0.4021376667,
                0.1644565238,
                -0.181026381,
                -0.417227619,
                -0.65002,
                -0.8648155714,
                -1.0616143333,
            ],
            TOL,
        );
    }

    #[test]
    fn weights_match_scipy() {
        close(
            &savgol_coeffs(5, 2).unwrap(),
            &[
                -0.0857142857,
                0.3428571429,
                0.4857142857,
                0.3428571429,
                -0.0857142857,
            ],
            TOL,
        );
        close(
            &causal_weights(5, 2).unwrap(),
            &[
                0.0857142857,
                -0.1428571429,
                -0.0857142857,
                0.2571428571,
                0.8857142857,
            ],
            TOL,
        );
        close(
            &causal_weights(7, 2).unwrap(),
            &[
                0.119047619,
                -0.0714285714,
                -0.1428571429,
                -0.0952380952,
                0.0714285714,
                0.3571428571,
                0.7619047619,
            ],
            TOL,
        );
    }

    fn run_stream(x: &[f64], config: SavgolConfig) -> Vec<f64> {
        let mut s = SavitzkyGolay::new(config).unwrap();
        x.iter().map(|&v| s.smooth(&[v])[0]).collect()
    }

    #[test]
    fn causal_stream_matches_reference_including_warmup() {
        let causal = |window, order| SavgolConfig {
            window,
            order,
            mode: StreamMode::Causal,
        };
        close(
            &run_stream(&X3, causal(7, 2)),
            &[
                0.1,
                0.19552,
                0.664642,
                0.72452895,
                1.0134750286,
                0.9637717143,
                1.0503323333,
                0.8090106905,
                0.7375121429,
                0.3580449524,
                0.1886836905,
                -0.2396215952,
                -0.4044322619,
                -0.7752060476,
                -0.834643881,
                -1.0616143333,
            ],
            TOL,
        );
        close(
            &run_stream(&X1, causal(5, 2)),
            &[
                2.,
                2.,
                5.,
                2.45,
                0.8571428571,
                -0.4571428571,
                0.9428571429,
                3.8285714286,
                9.,
            ],
            TOL,
        );
        // The causal value equals the last sample of the interp filter on the trailing window.
        let interp = savgol_filter(&X3[4..11], 7, 2, EdgeMode::Interp).unwrap();
        assert!((run_stream(&X3[..11], causal(7, 2))[10] - interp[6]).abs() < 1e-12);
    }

    #[test]
    fn centred_stream_lags_by_half_a_window() {
        let cfg = SavgolConfig {
            window: 7,
            order: 2,
            mode: StreamMode::Centred,
        };
        let out = run_stream(&X3, cfg);
        let batch = savgol_filter(&X3, 7, 2, EdgeMode::Interp).unwrap();
        assert_eq!(SavitzkyGolay::new(cfg).unwrap().delay(), 3);
        // Once the window is full, the output after pushing sample n is the centred value at n - 3.
        for n in 6..X3.len() {
            assert!((out[n] - batch[n - 3]).abs() < 1e-12, "n = {n}");
        }
        // The first output is the first sample (a degree-0 fit of one sample).
        assert_eq!(out[0], X3[0]);
        // At the end, the values still owed are the batch filter's last three (its `interp` end:
        // the fit over the last window), so a stream plus its flush is the whole centred filter.
        let mut st = SavitzkyGolay::new(cfg).unwrap();
        for &x in X3.iter() {
            st.smooth(&[x, -x]);
        }
        let tail = st.flush();
        assert_eq!(tail.len(), 3);
        for (i, v) in tail.iter().enumerate() {
            let want = batch[X3.len() - 3 + i];
            assert!(
                (v[0] - want).abs() < 1e-12 && (v[1] + want).abs() < 1e-12,
                "{i}"
            );
        }
        // Fewer samples than the delay: one value per sample, the fit over what there is.
        let mut st = SavitzkyGolay::new(cfg).unwrap();
        st.smooth(&[1.0]);
        st.smooth(&[3.0]);
        let tail = st.flush();
        assert_eq!(tail.len(), 2);
        assert!((tail[0][0] - 1.0).abs() < 1e-12 && (tail[1][0] - 3.0).abs() < 1e-12);
        // A causal filter owes nothing.
        let mut c = SavitzkyGolay::new(SavgolConfig::default()).unwrap();
        c.smooth(&[1.0]);
        assert!(c.flush().is_empty());
    }

    #[test]
    fn multichannel_reset_and_polynomials_preserved() {
        let mut s = SavitzkyGolay::new(SavgolConfig::default()).unwrap();
        // A quadratic passes an order-2 filter unchanged in every channel and at every step.
        for k in 0..20 {
            let t = k as f64;
            let out = s.smooth(&[t * t, 3.0 - t, 1.0]);
            close(&out, &[t * t, 3.0 - t, 1.0], 1e-9);
        }
        s.reset();
        assert_eq!(s.smooth(&[5.0, 6.0, 7.0]), vec![5.0, 6.0, 7.0]);
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(matches!(
            savgol_coeffs(4, 2),
            Err(SavgolError::Window { .. })
        ));
        assert!(matches!(
            savgol_coeffs(5, 5),
            Err(SavgolError::Order { .. })
        ));
        assert!(matches!(
            savgol_filter(&X1[..3], 5, 2, EdgeMode::Interp),
            Err(SavgolError::TooShort { .. })
        ));
        assert!(SavitzkyGolay::new(SavgolConfig {
            window: 0,
            order: 0,
            mode: StreamMode::Causal
        })
        .is_err());
        assert!(SavitzkyGolay::new(SavgolConfig {
            window: 6,
            order: 2,
            mode: StreamMode::Causal
        })
        .is_ok());
        assert!(SavitzkyGolay::new(SavgolConfig {
            window: 6,
            order: 2,
            mode: StreamMode::Centred
        })
        .is_err());
    }

    #[test]
    fn registered_and_config_errors_name_the_field() {
        let ctx = BuildContext::new("cfg.toml");
        let t: toml::Table = "kind = \"savgol\"\nwindow = 5\norder = 2".parse().unwrap();
        let mut s = ctx.build::<dyn Smoother>(&t, "motion.smoother").unwrap();
        assert_eq!(s.smooth(&[1.0]), vec![1.0]);
        let t: toml::Table = "kind = \"savgol\"\nwindow = 5\norder = 7".parse().unwrap();
        let e = ctx
            .build::<dyn Smoother>(&t, "motion.smoother")
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("order") && e.contains("motion.smoother") && e.contains("cfg.toml"),
            "{e}"
        );
        let t: toml::Table = "kind = \"savgol\"\nwindw = 5".parse().unwrap();
        let e = ctx
            .build::<dyn Smoother>(&t, "motion.smoother")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("windw"), "{e}");
    }

    /// The error of building `[motion.smoother]` = `{ kind = "savgol", <fields> }`.
    fn build_error(fields: &str) -> String {
        let t: toml::Table = format!("kind = \"savgol\"\n{fields}").parse().unwrap();
        match BuildContext::new("cfg.toml").build::<dyn Smoother>(&t, "motion.smoother") {
            Ok(_) => panic!("`{fields}` was accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn window_and_order_are_bounded_naming_key_value_and_range() {
        // A huge window panicked (capacity overflow); window 30000 took 41 s and 5 GB to set up.
        for (fields, want) in [
            (
                "window = 9223372036854775807",
                "`window` = 9223372036854775807 is out of range: must be an integer in [1, 1001]",
            ),
            (
                "window = 30000",
                "`window` = 30000 is out of range: must be an integer in [1, 1001]",
            ),
            (
                "window = 1003\nmode = \"centred\"",
                "`window` = 1003 is out of range: must be an integer in [1, 1001]",
            ),
            (
                "window = 1000\nmode = \"centred\"",
                "`window` = 1000 is out of range: must be an odd integer in [1, 1001]",
            ),
            (
                "window = 0",
                "`window` = 0 is out of range: must be an integer in [1, 1001]",
            ),
            (
                "window = 101\norder = 11",
                "`order` = 11 is out of range: must be an integer in [0, 10]",
            ),
            (
                "window = 5\norder = 9223372036854775807",
                "`order` = 9223372036854775807 is out of range: must be an integer in [0, 10]",
            ),
            (
                "window = 5\norder = 7",
                "`order` = 7 is out of range: must be an integer in [0, 10] and below `window` (5)",
            ),
        ] {
            let e = build_error(fields);
            assert!(
                e.contains(want) && e.contains("motion.smoother") && e.contains("cfg.toml"),
                "`{fields}`: {e}"
            );
        }
        // The largest window and order set up quickly and smooth a polynomial exactly.
        let start = std::time::Instant::now();
        let mut s = SavitzkyGolay::new(SavgolConfig {
            window: MAX_WINDOW,
            order: MAX_ORDER,
            mode: StreamMode::Centred,
        })
        .unwrap();
        assert!(
            start.elapsed().as_secs_f64() < 10.0,
            "{:?}",
            start.elapsed()
        );
        assert_eq!(s.delay(), 500);
        for k in 0..MAX_WINDOW + 10 {
            let v = s.smooth(&[3.0 - 0.5 * k as f64])[0];
            if k >= MAX_WINDOW - 1 {
                let want = 3.0 - 0.5 * (k - 500) as f64;
                assert!((v - want).abs() < 1e-6, "{k}: {v} vs {want}");
            }
        }
        assert_eq!(s.flush().len(), 500);
    }

    use rotrack_testkit::Lcg;

    #[test]
    fn mutated_configs_never_panic() {
        // Edge and random values for each key, through the registry's build; every smoother that
        // builds smooths a few samples and flushes. A panic fails the test.
        const VALUES: &[&str] = &[
            "0",
            "1",
            "2",
            "3",
            "4",
            "5",
            "7",
            "10",
            "11",
            "12",
            "100",
            "1000",
            "1001",
            "1002",
            "1003",
            "30000",
            "9223372036854775807",
            "-1",
            "-9223372036854775808",
            "nan",
            "inf",
            "-inf",
            "1.5",
            "-0.0",
            "1e300",
            "\"causal\"",
            "\"centred\"",
            "\"centered\"",
            "\"x\"",
            "true",
            "[]",
        ];
        let keys = ["window", "order", "mode"];
        let ctx = BuildContext::new("mutated.toml");
        let mut rng = Lcg(29);
        let (mut built, mut refused) = (0usize, 0usize);
        for _ in 0..2500 {
            let mut text = String::from("kind = \"savgol\"\n");
            for key in keys {
                let typical = match key {
                    "window" => rng.below(40).to_string(),
                    "order" => rng.below(12).to_string(),
                    _ => ["\"causal\"", "\"centred\""][rng.below(2)].to_string(),
                };
                match rng.below(5) {
                    0 => {}
                    1 | 2 => text.push_str(&format!("{key} = {typical}\n")),
                    _ => text.push_str(&format!("{key} = {}\n", VALUES[rng.below(VALUES.len())])),
                }
            }
            let t: toml::Table = text.parse().unwrap();
            let outcome = std::panic::catch_unwind(|| {
                let mut s = ctx.build::<dyn Smoother>(&t, "motion.smoother")?;
                for k in 0..12 {
                    let out = s.smooth(&[k as f64, -(k as f64)]);
                    assert!(out.iter().all(|v| v.is_finite()), "{out:?}");
                }
                s.flush();
                Ok::<_, Error>(())
            });
            match outcome {
                Ok(Ok(())) => built += 1,
                Ok(Err(e)) => {
                    let e = e.to_string();
                    assert!(e.contains("motion.smoother") && e.contains("savgol"), "{e}");
                    refused += 1;
                }
                Err(_) => panic!("savgol config\n{text}panicked"),
            }
        }
        eprintln!("savgol: {built} mutated configs built and ran, {refused} refused");
        assert!(
            built > 400 && refused > 400,
            "{built} built, {refused} refused"
        );
    }
}
