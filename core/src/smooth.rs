//! Smoothing noisy point data: local polynomial fits, convolution with box,
//! tent and Gaussian kernels, and a streaming filter for setpoints arriving
//! one at a time.
//!
//! Parent, "Working with paths": "Smoothing data".
//!
//! ```
//! use servoease::smooth::Kernel;
//! // The tent over a step: 1/8·v1 + 3/4·v2 + 1/8·v3.
//! let w = Kernel::Tent { half_width: 1.0_f64 }.weights::<3>()?;
//! assert_eq!(w.taps(), &[0.125, 0.75, 0.125]);
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::error::{Error, positive_limit};
use crate::vector::{add, axpy, scale, sub};
use heapless::{Deque, Vec};

/// New estimate of each point from a cubic through its four neighbours
/// (two each side), averaged with the point itself; the second and
/// next-to-last points use a parabola through their three adjacent points;
/// the end points are kept.
///
/// The cubic through `P(i−2), P(i−1), P(i+1), P(i+2)` at `−2, −1, 1, 2`,
/// evaluated at 0, is `(−P(i−2) + 4P(i−1) + 4P(i+1) − P(i+2))/6`; the
/// parabola through `P0, P2, P3` at `−1, 1, 2`, evaluated at 0, is
/// `P2 + (P0 − P3)/3` (the notes: "construct vector from P3 to P0, add 1/3
/// of the vector to P2").
///
/// # Errors
/// [`Error::TooFewKeys`] for fewer than 4 points, [`Error::LengthMismatch`]
/// if `out` is not as long as `points`.
pub fn fit<F: Float, const D: usize>(points: &[[F; D]], out: &mut [[F; D]]) -> Result<(), Error> {
    let n = points.len();
    if n < 4 {
        return Err(Error::TooFewKeys);
    }
    if out.len() != n {
        return Err(Error::LengthMismatch);
    }
    let p = |i: usize| points.get(i).copied().unwrap_or([F::ZERO; D]);
    let third = F::ONE / F::from_f64(3.0);
    let sixth = F::ONE / F::from_f64(6.0);
    for (i, o) in out.iter_mut().enumerate() {
        let est = if i == 0 || i == n - 1 {
            p(i)
        } else if i == 1 {
            axpy(p(2), sub(p(0), p(3)), third)
        } else if i == n - 2 {
            axpy(p(n - 3), sub(p(n - 1), p(n - 4)), third)
        } else {
            let four = F::from_f64(4.0);
            let inner = scale(add(p(i - 1), p(i + 1)), four);
            scale(sub(inner, add(p(i - 2), p(i + 2))), sixth)
        };
        *o = scale(add(est, p(i)), F::HALF);
    }
    Ok(())
}

/// A smoothing kernel of unit area, applied to data taken as a step
/// function (each sample holds over a unit cell), as in the notes' tent over
/// a step.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kernel<F> {
    /// Constant `1/(2w)` on `[−w, w]`.
    Box {
        /// Half width `w`, in samples.
        half_width: F,
    },
    /// Triangle of height `1/w` on `[−w, w]`.
    Tent {
        /// Half width `w`, in samples.
        half_width: F,
    },
    /// `1/(σ√(2π))·exp(−x²/(2σ²))`, cut at `±(3σ + 1/2)` and renormalized.
    Gaussian {
        /// Standard deviation `σ`, in samples.
        sigma: F,
    },
}

/// The weights of a [`Kernel`] over `K` consecutive samples (`K` odd,
/// centred).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct Weights<F, const K: usize> {
    taps: [F; K],
}

impl<F: Float> Kernel<F> {
    /// Area of the kernel over `[a, b]`.
    fn area(&self, a: F, b: F) -> F {
        match *self {
            Kernel::Box { half_width: w } => {
                let (a, b) = (a.max(-w), b.min(w));
                if b > a {
                    (b - a) / (F::TWO * w)
                } else {
                    F::ZERO
                }
            }
            Kernel::Tent { half_width: w } => {
                // Cumulative area of the tent from −w to x.
                let cdf = |x: F| {
                    let x = x.clamp(-w, w);
                    if x <= F::ZERO {
                        F::HALF * (x + w).sq() / (w * w)
                    } else {
                        F::ONE - F::HALF * (w - x).sq() / (w * w)
                    }
                };
                cdf(b) - cdf(a)
            }
            Kernel::Gaussian { sigma } => {
                let k = F::ONE / (sigma * F::TWO.sqrt());
                F::HALF * ((b * k).erf() - (a * k).erf())
            }
        }
    }

    /// How many samples each side the kernel reaches.
    pub fn reach(&self) -> F {
        match *self {
            Kernel::Box { half_width } | Kernel::Tent { half_width } => {
                (half_width - F::HALF).ceil()
            }
            Kernel::Gaussian { sigma } => (F::from_f64(3.0) * sigma).ceil(),
        }
    }

    /// The kernel's weights on `K` taps: tap `j` is the kernel's area over
    /// the cell `[j − ½, j + ½]` around offset `j`, normalized to sum to 1.
    ///
    /// # Errors
    /// [`Error::NonPositiveLimit`] / [`Error::NotFinite`] for a bad width,
    /// [`Error::BadWindow`] if `K` is even or too small for the kernel's
    /// reach (`2·reach + 1`).
    pub fn weights<const K: usize>(&self) -> Result<Weights<F, K>, Error> {
        match *self {
            Kernel::Box { half_width: w } | Kernel::Tent { half_width: w } => positive_limit(w)?,
            Kernel::Gaussian { sigma } => positive_limit(sigma)?,
        };
        if K.is_multiple_of(2) || F::from_usize(K) < F::TWO * self.reach() + F::ONE {
            return Err(Error::BadWindow);
        }
        let r = F::from_usize(K / 2);
        let mut taps = [F::ZERO; K];
        let mut sum = F::ZERO;
        for (j, t) in taps.iter_mut().enumerate() {
            let x = F::from_usize(j) - r;
            *t = self.area(x - F::HALF, x + F::HALF);
            sum += *t;
        }
        taps.iter_mut().for_each(|t| *t = *t / sum);
        Ok(Weights { taps })
    }
}

impl<F: Float, const K: usize> Weights<F, K> {
    /// The weights, from offset `−K/2` to `K/2`.
    pub fn taps(&self) -> &[F; K] {
        &self.taps
    }

    /// Delay of the streaming filter, in samples: `K/2`.
    pub fn delay(&self) -> usize {
        K / 2
    }
}

/// Convolves `points` with `weights` into `out`; beyond either end the end
/// value is repeated (so constant data stays constant).
///
/// # Errors
/// [`Error::LengthMismatch`] if `out` is not as long as `points`.
pub fn convolve<F: Float, const D: usize, const K: usize>(
    points: &[[F; D]],
    weights: &Weights<F, K>,
    out: &mut [[F; D]],
) -> Result<(), Error> {
    if out.len() != points.len() {
        return Err(Error::LengthMismatch);
    }
    let n = points.len();
    let r = K / 2;
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = [F::ZERO; D];
        for (j, &w) in weights.taps.iter().enumerate() {
            let k = (i + j).saturating_sub(r).min(n.saturating_sub(1));
            if let Some(p) = points.get(k) {
                acc = axpy(acc, *p, w);
            }
        }
        *o = acc;
    }
    Ok(())
}

/// Smooths setpoints one at a time with a fixed delay of `K/2` samples: the
/// output for sample `i` comes out when sample `i + K/2` goes in. The same
/// result as [`convolve`] over the whole stream, end values repeated.
///
/// ```
/// use servoease::smooth::{Kernel, StreamFilter};
/// let w = Kernel::Tent { half_width: 1.0_f64 }.weights::<3>()?;
/// let mut f = StreamFilter::<f64, 1, 3>::new(w);
/// assert_eq!(f.push([0.0]), None);        // waits one sample
/// assert_eq!(f.push([0.0]), Some([0.0]));
/// assert_eq!(f.push([8.0]), Some([1.0])); // 1/8 of the step
/// assert_eq!(f.finish().collect::<Vec<_>>(), [[7.0]]);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct StreamFilter<F, const D: usize, const K: usize> {
    weights: Weights<F, K>,
    window: Deque<[F; D], K>,
    pushed: usize,
    emitted: usize,
}

impl<F: Float, const D: usize, const K: usize> StreamFilter<F, D, K> {
    /// A filter with these weights.
    pub fn new(weights: Weights<F, K>) -> Self {
        StreamFilter {
            weights,
            window: Deque::new(),
            pushed: 0,
            emitted: 0,
        }
    }

    fn output(&self) -> [F; D] {
        self.window
            .iter()
            .zip(self.weights.taps.iter())
            .fold([F::ZERO; D], |acc, (p, &w)| axpy(acc, *p, w))
    }

    fn shift_in(&mut self, p: [F; D]) {
        if self.window.is_full() {
            let _ = self.window.pop_front();
        }
        let _ = self.window.push_back(p);
    }

    /// Feeds one sample; returns the smoothed sample `K/2` back, once there
    /// is one.
    pub fn push(&mut self, p: [F; D]) -> Option<[F; D]> {
        if self.pushed == 0 {
            // Repeat the first value before the start.
            for _ in 0..K / 2 {
                self.shift_in(p);
            }
        }
        self.shift_in(p);
        self.pushed += 1;
        if self.window.is_full() {
            self.emitted += 1;
            Some(self.output())
        } else {
            None
        }
    }

    /// Ends the stream: the last `K/2` smoothed samples, computed with the
    /// last value repeated past the end.
    pub fn finish(mut self) -> impl Iterator<Item = [F; D]> {
        let last = self.window.back().copied();
        let mut out: Vec<[F; D], K> = Vec::new();
        if let Some(last) = last {
            for _ in self.emitted..self.pushed {
                self.shift_in(last);
                while !self.window.is_full() {
                    self.shift_in(last);
                }
                let _ = out.push(self.output());
            }
        }
        out.into_iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fits_reproduce_cubic_and_parabolic_data() {
        // Points on a cubic are their own cubic-fit estimate, and points on
        // a parabola their own parabola estimate: smoothing leaves them.
        let cubic: std::vec::Vec<[f64; 1]> = (0..9)
            .map(|i| {
                let x = i as f64;
                [x * x * x - 2.0 * x]
            })
            .collect();
        let mut out = [[0.0; 1]; 9];
        fit(&cubic, &mut out).unwrap();
        for i in 2..7 {
            assert!((out[i][0] - cubic[i][0]).abs() < 1e-12);
        }
        let parabola: std::vec::Vec<[f64; 2]> = (0..6)
            .map(|i| {
                let x = i as f64;
                [x, x * x]
            })
            .collect();
        let mut out = [[0.0; 2]; 6];
        fit(&parabola, &mut out).unwrap();
        assert_eq!(out[0], parabola[0]);
        assert!((out[1][1] - 1.0).abs() < 1e-12 && (out[4][1] - 16.0).abs() < 1e-12);
        // A spike is halved by the averaging and spread by the fit.
        let mut spike = [[0.0; 1]; 7];
        spike[3] = [6.0];
        let mut out = [[0.0; 1]; 7];
        fit(&spike, &mut out).unwrap();
        assert_eq!(out[3], [3.0]);
        assert_eq!(out[2], [2.0]); // (4·6/6 + 0)/2
        assert_eq!(fit(&spike[..3], &mut out[..3]), Err(Error::TooFewKeys));
    }

    #[test]
    fn kernel_weights_are_their_areas() {
        let t = Kernel::Tent { half_width: 1.0 }.weights::<3>().unwrap();
        assert_eq!(t.taps(), &[0.125, 0.75, 0.125]);
        let b = Kernel::Box { half_width: 1.5 }.weights::<3>().unwrap();
        for w in b.taps() {
            assert!((w - 1.0 / 3.0).abs() < 1e-15);
        }
        // Box of half width 1: the end cells are half covered.
        let b = Kernel::Box { half_width: 1.0 }.weights::<3>().unwrap();
        assert_eq!(b.taps(), &[0.25, 0.5, 0.25]);
        // Gaussian: against erf-free reference by Simpson integration.
        let g = Kernel::Gaussian { sigma: 1.0 }.weights::<7>().unwrap();
        let pdf = |x: f64| (-x * x / 2.0).exp() / (2.0 * core::f64::consts::PI).sqrt();
        let raw: std::vec::Vec<f64> = (0..7)
            .map(|j| crate::testing::simpson(pdf, j as f64 - 3.5, j as f64 - 2.5, 200))
            .collect();
        let sum: f64 = raw.iter().sum();
        for (w, r) in g.taps().iter().zip(&raw) {
            assert!((w - r / sum).abs() < 1e-10, "{w} {}", r / sum);
        }
        assert_eq!(
            Kernel::Gaussian { sigma: 1.0 }.weights::<5>().err(),
            Some(Error::BadWindow)
        );
        assert_eq!(
            Kernel::Tent { half_width: 1.0 }.weights::<4>().err(),
            Some(Error::BadWindow)
        );
        assert_eq!(
            Kernel::Tent { half_width: 0.0 }.weights::<3>().err(),
            Some(Error::NonPositiveLimit)
        );
    }

    #[test]
    fn tent_over_a_step() {
        let step = [[1.0], [1.0], [1.0], [9.0], [9.0], [9.0]];
        let w = Kernel::Tent { half_width: 1.0 }.weights::<3>().unwrap();
        let mut out = [[0.0]; 6];
        convolve(&step, &w, &mut out).unwrap();
        assert_eq!(out[2], [1.0 / 8.0 + 3.0 / 4.0 + 9.0 / 8.0]);
        assert_eq!(out[0], [1.0]);
        assert_eq!(out[5], [9.0]);
    }

    proptest! {
        #[test]
        fn stream_filter_equals_batch_convolution(data in proptest::collection::vec(-100.0..100.0f64, 1..40), sigma in 0.3..1.5f64) {
            let w = Kernel::Gaussian { sigma }.weights::<11>().unwrap();
            let pts: std::vec::Vec<[f64; 1]> = data.iter().map(|&x| [x]).collect();
            let mut batch = std::vec![[0.0]; pts.len()];
            convolve(&pts, &w, &mut batch).unwrap();
            let mut f = StreamFilter::<f64, 1, 11>::new(w);
            let mut streamed: std::vec::Vec<[f64; 1]> = pts.iter().filter_map(|&p| f.push(p)).collect();
            streamed.extend(f.finish());
            prop_assert_eq!(streamed.len(), pts.len());
            for (a, b) in streamed.iter().zip(&batch) {
                prop_assert!((a[0] - b[0]).abs() < 1e-9);
            }
        }
    }
}
