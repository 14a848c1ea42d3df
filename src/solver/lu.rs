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
    pivots: [usize; N],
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
        let mut pivots = [0; N];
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
            pivots[k] = pivot;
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
        Some(Lu { factors: a, inverse_diagonal, pivots })
    }

    /// Solves A·x = b.
    #[inline(always)]
    pub fn solve(&self, b: SVector<f64, N>) -> SVector<f64, N> {
        let mut x = [0.0; N];
        x.copy_from_slice(b.as_slice());
        for k in 0..N {
            x.swap(k, self.pivots[k]);
        }
        for i in 0..N {
            let row = &self.factors[i];
            let mut sum = x[i];
            for j in 0..i {
                sum -= row[j] * x[j];
            }
            x[i] = sum;
        }
        for i in (0..N).rev() {
            let row = &self.factors[i];
            let mut sum = x[i];
            for j in i + 1..N {
                sum -= row[j] * x[j];
            }
            x[i] = sum * self.inverse_diagonal[i];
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
