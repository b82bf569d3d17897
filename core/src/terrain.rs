//! Paths on a height field `z = f(x, y)`: follow the downhill direction
//! with a fixed step until a minimum or the edge (Parent, "Path finding -
//! downhill").
//!
//! ```
//! use servoease::terrain::{downhill, FnField, Stop};
//! // A bowl with its minimum at (1, 2).
//! let bowl = FnField::new(|x: f64, y: f64| (x - 1.0).powi(2) + (y - 2.0).powi(2), [-5.0, -5.0], [5.0, 5.0])?;
//! let mut path = heapless::Vec::<[f64; 2], 256>::new();
//! let stop = downhill(&bowl, [4.0, -2.0], 0.05, &mut path)?;
//! assert_eq!(stop, Stop::Minimum);
//! let end = path.last().unwrap();
//! assert!((end[0] - 1.0).abs() < 0.05 && (end[1] - 2.0).abs() < 0.05);
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::error::{Error, finite, positive_limit};
use heapless::Vec;

/// A height field over a rectangle of the plane.
pub trait HeightField<F: Float> {
    /// Height at `(x, y)`.
    fn height(&self, x: F, y: F) -> F;
    /// Gradient `[∂z/∂x, ∂z/∂y]` at `(x, y)`.
    fn gradient(&self, x: F, y: F) -> [F; 2];
    /// Whether `(x, y)` lies on the field.
    fn contains(&self, x: F, y: F) -> bool;
}

/// A height field given by a function on `[min, max]`, with the gradient by
/// central differences.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct FnField<F, Z> {
    f: Z,
    min: [F; 2],
    max: [F; 2],
    h: F,
}

impl<F: Float, Z: Fn(F, F) -> F> FnField<F, Z> {
    /// The field `z = f(x, y)` on the rectangle from `min` to `max`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::EmptyRange`] for an empty rectangle.
    pub fn new(f: Z, min: [F; 2], max: [F; 2]) -> Result<Self, Error> {
        for &v in min.iter().chain(max.iter()) {
            finite(v)?;
        }
        let [x0, y0] = min;
        let [x1, y1] = max;
        if x1 <= x0 || y1 <= y0 {
            return Err(Error::EmptyRange);
        }
        let span = (x1 - x0).max(y1 - y0);
        Ok(FnField {
            f,
            min,
            max,
            h: span * F::from_f64(1e-6),
        })
    }
}

impl<F: Float, Z: Fn(F, F) -> F> HeightField<F> for FnField<F, Z> {
    fn height(&self, x: F, y: F) -> F {
        (self.f)(x, y)
    }
    fn gradient(&self, x: F, y: F) -> [F; 2] {
        let (f, h) = (&self.f, self.h);
        let k = F::HALF / h;
        [
            (f(x + h, y) - f(x - h, y)) * k,
            (f(x, y + h) - f(x, y - h)) * k,
        ]
    }
    fn contains(&self, x: F, y: F) -> bool {
        let ([x0, y0], [x1, y1]) = (self.min, self.max);
        x >= x0 && x <= x1 && y >= y0 && y <= y1
    }
}

/// A height field sampled on a `W × H` grid with spacing `cell`, from the
/// origin, interpolated bilinearly; `heights[j][i]` is the height at
/// `(i·cell, j·cell)`.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct Grid<F, const W: usize, const H: usize> {
    heights: [[F; W]; H],
    cell: F,
}

impl<F: Float, const W: usize, const H: usize> Grid<F, W, H> {
    /// A grid of heights with the given cell size.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveLimit`].
    pub fn new(heights: [[F; W]; H], cell: F) -> Result<Self, Error> {
        const { assert!(W >= 2 && H >= 2, "a grid needs at least 2 × 2 samples") };
        for &z in heights.iter().flatten() {
            finite(z)?;
        }
        Ok(Grid {
            heights,
            cell: positive_limit(cell)?,
        })
    }

    /// `(i, j, fx, fy)`: the cell holding `(x, y)` and the position in it.
    fn locate(&self, x: F, y: F) -> (usize, usize, F, F) {
        let gx = (x / self.cell).clamp(F::ZERO, F::from_usize(W - 1));
        let gy = (y / self.cell).clamp(F::ZERO, F::from_usize(H - 1));
        let i = (gx.floor().to_f64() as usize).min(W - 2);
        let j = (gy.floor().to_f64() as usize).min(H - 2);
        let fx = gx - F::from_usize(i);
        let fy = gy - F::from_usize(j);
        (i, j, fx, fy)
    }

    fn corners(&self, i: usize, j: usize) -> [F; 4] {
        let z = |i: usize, j: usize| {
            self.heights
                .get(j)
                .and_then(|r| r.get(i))
                .copied()
                .unwrap_or(F::ZERO)
        };
        [z(i, j), z(i + 1, j), z(i, j + 1), z(i + 1, j + 1)]
    }
}

impl<F: Float, const W: usize, const H: usize> HeightField<F> for Grid<F, W, H> {
    fn height(&self, x: F, y: F) -> F {
        let (i, j, fx, fy) = self.locate(x, y);
        let [z00, z10, z01, z11] = self.corners(i, j);
        let bottom = z00 + (z10 - z00) * fx;
        let top = z01 + (z11 - z01) * fx;
        bottom + (top - bottom) * fy
    }
    fn gradient(&self, x: F, y: F) -> [F; 2] {
        let (i, j, fx, fy) = self.locate(x, y);
        let [z00, z10, z01, z11] = self.corners(i, j);
        let dx = ((z10 - z00) * (F::ONE - fy) + (z11 - z01) * fy) / self.cell;
        let dy = ((z01 - z00) * (F::ONE - fx) + (z11 - z10) * fx) / self.cell;
        [dx, dy]
    }
    fn contains(&self, x: F, y: F) -> bool {
        let w = F::from_usize(W - 1) * self.cell;
        let h = F::from_usize(H - 1) * self.cell;
        x >= F::ZERO && x <= w && y >= F::ZERO && y <= h
    }
}

/// Why a downhill path ended.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// The next step would not go lower (or the slope vanished): within a
    /// step of a minimum.
    Minimum,
    /// The next step would leave the field.
    Edge,
    /// `out` is full.
    Full,
}

/// Walks downhill from `start` in steps of length `step` along `−∇z`,
/// writing each point (the start first) to `out`, until a minimum, the edge
/// or `out` is full.
///
/// # Errors
/// [`Error::NotFinite`], [`Error::NonPositiveLimit`] for the step,
/// [`Error::OutOfRange`] if `start` is off the field.
pub fn downhill<F: Float, Z: HeightField<F> + ?Sized, const M: usize>(
    field: &Z,
    start: [F; 2],
    step: F,
    out: &mut Vec<[F; 2], M>,
) -> Result<Stop, Error> {
    let step = positive_limit(step)?;
    let [mut x, mut y] = [finite(start[0])?, finite(start[1])?];
    if !field.contains(x, y) {
        return Err(Error::OutOfRange);
    }
    out.clear();
    if out.push([x, y]).is_err() {
        return Ok(Stop::Full);
    }
    loop {
        let [gx, gy] = field.gradient(x, y);
        let g = (gx * gx + gy * gy).sqrt();
        if g <= F::ZERO || !g.is_finite() {
            return Ok(Stop::Minimum);
        }
        let (nx, ny) = (x - step * gx / g, y - step * gy / g);
        if !field.contains(nx, ny) {
            return Ok(Stop::Edge);
        }
        if field.height(nx, ny) >= field.height(x, y) {
            return Ok(Stop::Minimum);
        }
        if out.push([nx, ny]).is_err() {
            return Ok(Stop::Full);
        }
        (x, y) = (nx, ny);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walks_straight_down_a_bowl_and_stops_at_the_bottom() {
        let bowl = FnField::new(
            |x: f64, y: f64| x * x + 4.0 * y * y,
            [-3.0, -3.0],
            [3.0, 3.0],
        )
        .unwrap();
        let mut path = Vec::<[f64; 2], 1024>::new();
        assert_eq!(
            downhill(&bowl, [2.0, 1.0], 0.01, &mut path).unwrap(),
            Stop::Minimum
        );
        let end = path.last().unwrap();
        assert!(end[0].hypot(end[1]) < 0.02);
        // Every step has the step length and goes down.
        for w in path.windows(2) {
            let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!((d - 0.01).abs() < 1e-12);
            assert!(bowl.height(w[1][0], w[1][1]) < bowl.height(w[0][0], w[0][1]));
        }
        // The first step is along −∇ = −(2x, 8y) = −(4, 8).
        let (dx, dy) = (path[1][0] - 2.0, path[1][1] - 1.0);
        assert!((dy / dx - 2.0).abs() < 1e-6);
    }

    #[test]
    fn stops_at_the_edge_of_a_slope_and_when_full() {
        let slope = FnField::new(|x: f64, _y: f64| x, [0.0, 0.0], [1.0, 1.0]).unwrap();
        let mut path = Vec::<[f64; 2], 64>::new();
        assert_eq!(
            downhill(&slope, [0.95, 0.5], 0.1, &mut path).unwrap(),
            Stop::Edge
        );
        assert_eq!(path.len(), 10);
        let mut short = Vec::<[f64; 2], 3>::new();
        assert_eq!(
            downhill(&slope, [0.95, 0.5], 0.1, &mut short).unwrap(),
            Stop::Full
        );
        assert_eq!(
            downhill(&slope, [2.0, 0.5], 0.1, &mut path),
            Err(Error::OutOfRange)
        );
        assert_eq!(
            downhill(&slope, [0.5, 0.5], 0.0, &mut path),
            Err(Error::NonPositiveLimit)
        );
    }

    #[test]
    fn grid_is_bilinear_and_its_gradient_matches() {
        // Heights of z = 2x + 3y + xy on a 4×3 grid reproduce it exactly
        // (bilinear in each cell).
        let z = |x: f64, y: f64| 2.0 * x + 3.0 * y + x * y;
        let mut h = [[0.0; 4]; 3];
        for (j, row) in h.iter_mut().enumerate() {
            for (i, v) in row.iter_mut().enumerate() {
                *v = z(i as f64 * 0.5, j as f64 * 0.5);
            }
        }
        let g = Grid::new(h, 0.5).unwrap();
        for &(x, y) in &[(0.1, 0.2), (0.7, 0.9), (1.3, 0.4), (1.5, 1.0)] {
            assert!((g.height(x, y) - z(x, y)).abs() < 1e-12);
            let [gx, gy] = g.gradient(x, y);
            assert!((gx - (2.0 + y)).abs() < 1e-12 && (gy - (3.0 + x)).abs() < 1e-12);
        }
        assert!(g.contains(1.5, 1.0) && !g.contains(1.6, 0.0));
        let mut path = Vec::<[f64; 2], 256>::new();
        assert_eq!(
            downhill(&g, [1.4, 0.9], 0.05, &mut path).unwrap(),
            Stop::Edge
        );
    }
}
