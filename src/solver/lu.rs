//! LU factorization for small fixed-size matrices (nalgebra's generic LU
//! needs type-level sizes that const generics cannot name), which eliminates
//! first the states that the system declares to meet each other only on the
//! diagonal; partial pivoting for the rest, or its inverse when it is 2×2.

use nalgebra::{SMatrix, SVector};

/// LU of a matrix whose first m states in `order` (the "diagonal" ones)
/// meet each other only on the diagonal: they are eliminated by their
/// diagonal all at once, independently, and only the Schur complement of the
/// others is factored with partial pivoting, or inverted outright when it is
/// 2×2. With m = 0 it is the plain partial-pivoting LU. For the flexible
/// shaft (m = 4 of 6) the divisions no longer wait on each other, and a
/// solve is a few multiply-adds deep (timed chained on the shaft's matrix:
/// factorization and solve 138 ns dense, 37 with the diagonal states first,
/// 26 with the 2×2 inverse; a solve 35, 17, 10 ns). m is passed to every
/// call rather than kept, so that where it is a constant the loops unroll.
#[derive(Clone, Copy, Debug)]
pub struct Lu<const N: usize> {
    /// Position i of the permuted system holds state order[i].
    order: [usize; N],
    /// The permuted matrix: multipliers below the diagonal states' columns,
    /// their couplings to the others in their rows (divided by their
    /// diagonal when the trailing block is 2×2), and in the trailing block
    /// the Schur complement's LU or its 2×2 inverse.
    a: [[f64; N]; N],
    inverse_diagonal: [f64; N],
    /// Row exchanges inside the trailing block (positions m..N; none for
    /// the 2×2 inverse).
    rest_order: [usize; N],
}

// Index loops: with constant bounds they unroll; the iterator form of the
// solve measured slower.
#[allow(clippy::needless_range_loop)]
impl<const N: usize> Lu<N> {
    /// Factors shift·I − jacobian, a Rosenbrock method's iteration matrix,
    /// with its states in `order`, the first m of them diagonal; `None` if
    /// that structure does not hold or the matrix is singular (or not finite).
    #[inline(always)]
    pub fn new(shift: f64, jacobian: &SMatrix<f64, N, N>, order: &[usize; N], m: usize) -> Option<Self> {
        // Read straight from the Jacobian: a negated copy first cost an
        // eighth of a Rosenbrock attempt.
        let mut a: [[f64; N]; N] = std::array::from_fn(|i| std::array::from_fn(|j| -jacobian[(order[i], order[j])]));
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += shift;
        }
        for i in 0..m {
            for j in 0..m {
                if i != j && a[i][j] != 0.0 {
                    return None;
                }
            }
        }
        let mut inverse_diagonal = [0.0; N];
        for k in 0..m {
            let d = a[k][k];
            if !(d != 0.0 && d.is_finite()) {
                return None;
            }
            inverse_diagonal[k] = 1.0 / d;
        }
        for r in m..N {
            for k in 0..m {
                a[r][k] *= inverse_diagonal[k];
            }
            for j in m..N {
                let mut through = 0.0;
                for k in 0..m {
                    through += a[r][k] * a[k][j];
                }
                a[r][j] -= through;
            }
        }
        let mut rest_order: [usize; N] = std::array::from_fn(|k| k);
        if N - m == 2 {
            // A 2×2 Schur complement is inverted outright (Cramer's rule is
            // forward stable for 2×2): the solve then multiplies instead of
            // substituting, a shorter chain of dependent operations.
            let (p, q) = (m, m + 1);
            let determinant = a[p][p] * a[q][q] - a[p][q] * a[q][p];
            if !(determinant != 0.0 && determinant.is_finite()) {
                return None;
            }
            let inverse = 1.0 / determinant;
            (a[p][p], a[p][q], a[q][p], a[q][q]) =
                (a[q][q] * inverse, -a[p][q] * inverse, -a[q][p] * inverse, a[p][p] * inverse);
            for k in 0..m {
                for j in m..N {
                    a[k][j] *= inverse_diagonal[k];
                }
            }
            return Some(Lu { order: *order, a, inverse_diagonal, rest_order });
        }
        for k in m..N {
            let (mut pivot, mut largest) = (k, a[k][k].abs());
            for i in k + 1..N {
                if a[i][k].abs() > largest {
                    (pivot, largest) = (i, a[i][k].abs());
                }
            }
            if !(largest > 0.0 && largest.is_finite()) {
                return None;
            }
            rest_order.swap(pivot, k);
            a.swap(pivot, k);
            let inverse = 1.0 / a[k][k];
            inverse_diagonal[k] = inverse;
            for i in k + 1..N {
                let factor = a[i][k] * inverse;
                a[i][k] = factor;
                for j in k + 1..N {
                    a[i][j] -= factor * a[k][j];
                }
            }
        }
        Some(Lu { order: *order, a, inverse_diagonal, rest_order })
    }

    /// Solves A·x = b, with the m given to [`Lu::new`].
    #[inline(always)]
    pub fn solve(&self, b: SVector<f64, N>, m: usize) -> SVector<f64, N> {
        let a = &self.a;
        let permuted: [f64; N] = std::array::from_fn(|i| b[self.order[i]]);
        if N - m == 2 {
            return self.solve_with_inverse(permuted, m);
        }
        let mut x = permuted;
        // The trailing rows were exchanged with their multipliers: gather.
        for i in m..N {
            x[i] = permuted[self.rest_order[i]];
        }
        for r in m..N {
            for k in 0..m {
                x[r] -= a[r][k] * x[k];
            }
        }
        for j in m..N {
            let xj = x[j];
            for i in j + 1..N {
                x[i] -= a[i][j] * xj;
            }
        }
        for j in (m..N).rev() {
            x[j] *= self.inverse_diagonal[j];
            let xj = x[j];
            for i in m..j {
                x[i] -= a[i][j] * xj;
            }
        }
        for k in 0..m {
            let mut sum = x[k];
            for j in m..N {
                sum -= a[k][j] * x[j];
            }
            x[k] = sum * self.inverse_diagonal[k];
        }
        let mut result = SVector::zeros();
        for i in 0..N {
            result[self.order[i]] = x[i];
        }
        result
    }

    /// Row r of the permuted system less its diagonal states' terms, in two
    /// halves.
    #[inline(always)]
    fn reduced(&self, permuted: &[f64; N], r: usize, m: usize) -> f64 {
        let (mut even, mut odd) = (0.0, 0.0);
        for k in 0..m {
            if k % 2 == 0 {
                even += self.a[r][k] * permuted[k];
            } else {
                odd += self.a[r][k] * permuted[k];
            }
        }
        permuted[r] - (even + odd)
    }

    /// The solve when the trailing block is 2×2 and holds its inverse, and
    /// the diagonal states' couplings are already divided by their diagonal.
    #[inline(always)]
    fn solve_with_inverse(&self, permuted: [f64; N], m: usize) -> SVector<f64, N> {
        let a = &self.a;
        let (p, q) = (m, m + 1);
        let (rp, rq) = (self.reduced(&permuted, p, m), self.reduced(&permuted, q, m));
        let (xp, xq) = (a[p][p] * rp + a[p][q] * rq, a[q][p] * rp + a[q][q] * rq);
        let mut result = SVector::zeros();
        for k in 0..m {
            result[self.order[k]] = permuted[k] * self.inverse_diagonal[k] - (a[k][p] * xp + a[k][q] * xq);
        }
        result[self.order[p]] = xp;
        result[self.order[q]] = xq;
        result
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
        let solved = Lu::new(0.0, &-a, &[0, 1, 2], 0).unwrap().solve(a * x, 0);
        assert!((solved - x).amax() < 1e-14);
        let singular = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0);
        assert!(Lu::new(0.0, &-singular, &[0, 1, 2], 0).is_none());
        // A 2×2 trailing block is inverted outright; a singular one is refused.
        let singular = nalgebra::Matrix2::new(1.0, 2.0, 2.0, 4.0);
        assert!(Lu::new(0.0, &-singular, &[0, 1], 0).is_none());
        let a = nalgebra::Matrix2::new(1e-3, 2.0, 3.0, 4.0);
        let x = nalgebra::Vector2::new(-1.5, 0.25);
        let solved = Lu::new(0.0, &-a, &[1, 0], 0).unwrap().solve(a * x, 0);
        assert!((solved - x).amax() < 1e-14);
    }

    #[test]
    fn diagonal_first_agrees_with_nalgebras_factorization() {
        // States 0, 2, 4, 5 meet each other only on the diagonal; 1 and 3 are
        // coupled to all. Entries of very different sizes, as in the shaft.
        let mut a = SMatrix::<f64, 6, 6>::zeros();
        for (i, d) in [800.0, 900.0, 850.0, 1.3e5, 2.1e3, 3.0e3].iter().enumerate() {
            a[(i, i)] = *d;
        }
        for (i, j, v) in
            [(0, 1, -1.0), (2, 3, -1.0), (4, 1, 6.4e5), (5, 1, -8.5e5), (1, 0, 3.0), (1, 2, 5.0e4), (1, 3, 30.0)]
        {
            a[(i, j)] = v;
        }
        for (j, v) in [(0, 7.0), (1, 2.0e4), (2, 7.7e7), (4, 1.0e-3), (5, -1.2e-3)] {
            a[(3, j)] = v;
        }
        a[(1, 4)] = -1.5e-3;
        a[(1, 5)] = 1.5e-3;
        let order = [0, 2, 4, 5, 1, 3];
        let x = SVector::<f64, 6>::from([1.0, -2.0, 3.0e-4, 0.5, 2.0e5, -7.0e5]);
        let b = a * x;
        let reference = a.lu().solve(&b).unwrap();
        for m in [4, 0] {
            // A = shift·I − J with J = shift·I − A.
            let shift = 1.0e3;
            let jacobian = SMatrix::<f64, 6, 6>::identity() * shift - a;
            let solved = Lu::new(shift, &jacobian, &order, m).unwrap().solve(b, m);
            for i in 0..6 {
                let scale = x[i].abs().max(1.0);
                assert!((solved[i] - x[i]).abs() <= 1e-9 * scale, "m = {m}, state {i}: {}", solved[i]);
                assert!((solved[i] - reference[i]).abs() <= 1e-9 * scale, "m = {m}, state {i}");
            }
        }
        let mut coupled = a;
        coupled[(0, 2)] = 1.0;
        assert!(Lu::new(0.0, &-coupled, &order, 4).is_none(), "the structure is checked");
    }
}
