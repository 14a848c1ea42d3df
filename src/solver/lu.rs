//! In-place LU factorization with partial pivoting for small fixed-size
//! matrices (nalgebra's generic LU needs type-level sizes that const
//! generics cannot name).

use nalgebra::{SMatrix, SVector};

/// Factors of P·A = L·U, stored in one matrix, and the row permutation.
#[derive(Clone, Copy, Debug)]
pub struct Lu<const N: usize> {
    factors: SMatrix<f64, N, N>,
    pivots: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// Factors `a`; `None` if it is singular (or not finite).
    pub fn new(mut a: SMatrix<f64, N, N>) -> Option<Self> {
        let mut pivots = [0; N];
        for k in 0..N {
            let (mut pivot, mut largest) = (k, a[(k, k)].abs());
            for i in k + 1..N {
                if a[(i, k)].abs() > largest {
                    (pivot, largest) = (i, a[(i, k)].abs());
                }
            }
            if !(largest > 0.0 && largest.is_finite()) {
                return None;
            }
            pivots[k] = pivot;
            if pivot != k {
                a.swap_rows(pivot, k);
            }
            let inverse = 1.0 / a[(k, k)];
            for i in k + 1..N {
                let factor = a[(i, k)] * inverse;
                a[(i, k)] = factor;
                if factor != 0.0 {
                    for j in k + 1..N {
                        a[(i, j)] -= factor * a[(k, j)];
                    }
                }
            }
        }
        Some(Lu { factors: a, pivots })
    }

    /// Solves A·x = b.
    pub fn solve(&self, mut b: SVector<f64, N>) -> SVector<f64, N> {
        for k in 0..N {
            b.swap_rows(k, self.pivots[k]);
        }
        for i in 0..N {
            let mut sum = b[i];
            for j in 0..i {
                sum -= self.factors[(i, j)] * b[j];
            }
            b[i] = sum;
        }
        for i in (0..N).rev() {
            let mut sum = b[i];
            for j in i + 1..N {
                sum -= self.factors[(i, j)] * b[j];
            }
            b[i] = sum / self.factors[(i, i)];
        }
        b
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
