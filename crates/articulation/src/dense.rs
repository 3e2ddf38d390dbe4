//! Cholesky factorisation and solves on column-major slices, without allocation: the small
//! symmetric positive definite systems that are solved thousands of times per fit (a frame's
//! Levenberg–Marquardt step, a GP's Gram matrix, LLE reconstruction weights), where a general
//! decomposition's allocations and generic indexing cost more than the arithmetic.

/// Factor the symmetric positive definite n × n matrix `a` (column-major; its lower triangle
/// is read) in place into L with A = L·Lᵀ (in the lower triangle; the strict upper triangle is
/// left as it was). False, with `a` spoilt, when A is not positive definite.
pub(crate) fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    debug_assert_eq!(a.len(), n * n);
    // Left-looking: column j gets the updates of every column to its left, each a contiguous
    // run of one column, then its scaling.
    for j in 0..n {
        let (left, rest) = a.split_at_mut(j * n);
        let col_j = &mut rest[j..n];
        for col_k in left.chunks_exact(n) {
            let ljk = col_k[j];
            if ljk != 0.0 {
                for (v, &x) in col_j.iter_mut().zip(&col_k[j..]) {
                    *v -= x * ljk;
                }
            }
        }
        let d = col_j[0];
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let l = d.sqrt();
        col_j[0] = l;
        let inv = 1.0 / l;
        for v in &mut col_j[1..] {
            *v *= inv;
        }
    }
    true
}

/// Solve L·Lᵀ·x = b in place (`l` from [`cholesky_in_place`]).
pub(crate) fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for k in 0..n {
        let xk = b[k] / l[k * n + k];
        b[k] = xk;
        for (v, &x) in b[k + 1..n].iter_mut().zip(&l[k * n + k + 1..(k + 1) * n]) {
            *v -= x * xk;
        }
    }
    for i in (0..n).rev() {
        let col = &l[i * n + i + 1..(i + 1) * n];
        let s: f64 = col.iter().zip(&b[i + 1..n]).map(|(x, y)| x * y).sum();
        b[i] = (b[i] - s) / l[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn cholesky_solves_positive_definite_systems() {
        let mut rng = StdRng::seed_from_u64(5);
        for n in [1usize, 2, 7, 18, 50] {
            let b = DMatrix::<f64>::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let a = &b * b.transpose() + DMatrix::identity(n, n) * 0.1;
            let rhs = DVector::<f64>::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            let mut factor = a.as_slice().to_vec();
            assert!(cholesky_in_place(&mut factor, n));
            let l = DMatrix::from_fn(n, n, |i, j| if i >= j { factor[j * n + i] } else { 0.0 });
            assert!(
                (&l * l.transpose() - &a).amax() < 1e-10,
                "n = {n}: L·Lᵀ ≠ A"
            );
            let mut x = rhs.as_slice().to_vec();
            cholesky_solve(&factor, n, &mut x);
            let residual = &a * DVector::from_vec(x) - &rhs;
            assert!(residual.amax() < 1e-9, "n = {n}: {residual}");
        }
        let mut indefinite = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_in_place(&mut indefinite, 2));
        assert!(!cholesky_in_place(&mut [f64::NAN], 1));
    }
}
