//! In-place LU factorization with partial pivoting for small fixed-size
//! matrices (nalgebra's generic LU needs type-level sizes that const
//! generics cannot name).

use nalgebra::{SMatrix, SVector};

/// Factors of P·A = L·U in one row-major array (unit diagonal of L
/// implied), the reciprocal pivots and the row exchanges.
#[derive(Clone, Copy, Debug)]
pub struct Lu<const N: usize> {
    factors: [[f64; N]; N],
    inverse_diagonal: [f64; N],
    /// Row k of P·b is row order[k] of b: the exchanges as one gather.
    order: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// Factors `matrix`; `None` if it is singular (or not finite).
    pub fn new(matrix: SMatrix<f64, N, N>) -> Option<Self> {
        let mut a = [[0.0; N]; N];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, value) in row.iter_mut().enumerate() {
                *value = matrix[(i, j)];
            }
        }
        let mut order: [usize; N] = std::array::from_fn(|k| k);
        let mut inverse_diagonal = [0.0; N];
        for k in 0..N {
            let mut pivot = k;
            for i in k + 1..N {
                if a[i][k].abs() > a[pivot][k].abs() {
                    pivot = i;
                }
            }
            let largest = a[pivot][k].abs();
            if !(largest > 0.0 && largest.is_finite()) {
                return None;
            }
            order.swap(pivot, k);
            a.swap(pivot, k);
            let inverse = 1.0 / a[k][k];
            inverse_diagonal[k] = inverse;
            let pivot_row = a[k];
            for row in a.iter_mut().skip(k + 1) {
                let factor = row[k] * inverse;
                row[k] = factor;
                for j in k + 1..N {
                    row[j] -= factor * pivot_row[j];
                }
            }
        }
        Some(Lu { factors: a, inverse_diagonal, order })
    }

    /// Solves A·x = b. Column by column: once x_j is known it is taken out
    /// of every later row at once, so x_{j+1} waits on one multiply-add, not
    /// on a row's whole sum.
    // Index loops: with N fixed they unroll; the iterator form ran slower.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub fn solve(&self, b: SVector<f64, N>) -> SVector<f64, N> {
        let mut x: [f64; N] = std::array::from_fn(|k| b[self.order[k]]);
        for j in 0..N {
            let xj = x[j];
            for i in j + 1..N {
                x[i] -= self.factors[i][j] * xj;
            }
        }
        for j in (0..N).rev() {
            x[j] *= self.inverse_diagonal[j];
            let xj = x[j];
            for i in 0..j {
                x[i] -= self.factors[i][j] * xj;
            }
        }
        SVector::from(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn solves_a_system_that_needs_pivoting() {
        let a = Matrix3::new(0.0, 2.0, 1.0, 1.0, 1.0, 1.0, 4.0, -1.0, 3.0);
        let x = Vector3::new(1.0, -2.0, 3.0);
        let solved = Lu::new(a).unwrap().solve(a * x);
        assert!((solved - x).amax() < 1e-14);
        assert!(Lu::new(Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0)).is_none());
    }
}
