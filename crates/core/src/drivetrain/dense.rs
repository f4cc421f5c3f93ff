//! Small dense linear algebra for the drivetrain solver: row-major square matrices of a few
//! dozen entries, inverted by Gauss–Jordan elimination with partial pivoting.
//!
//! **Key decision:** hand-written rather than a linear-algebra crate. The matrices are at most
//! a few bodies or constraints wide, they are formed only when the drivetrain's structure
//! changes (a clutch locks, a gear engages) and cached, and the solver needs one thing a
//! general crate does not give directly: which constraint makes a matrix singular, so that a
//! redundant constraint can be dropped instead of failing.

/// Inverts the `n × n` row-major matrix `a` in place. On a (numerically) zero pivot returns
/// `Err(row)`: the original row that is a combination of the others.
pub fn invert(a: &mut [f64], n: usize) -> Result<(), usize> {
    debug_assert_eq!(a.len(), n * n);
    let scale = a
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(f64::MIN_POSITIVE);
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    // Which original row sits in each position (for the report of a redundant row).
    let mut origin: Vec<usize> = (0..n).collect();
    for col in 0..n {
        let (mut best, mut piv) = (col, a[col * n + col].abs());
        for r in col + 1..n {
            let v = a[r * n + col].abs();
            if v > piv {
                best = r;
                piv = v;
            }
        }
        if piv <= 1e-12 * scale {
            return Err(origin[col]);
        }
        if best != col {
            for k in 0..n {
                a.swap(col * n + k, best * n + k);
                inv.swap(col * n + k, best * n + k);
            }
            origin.swap(col, best);
        }
        let p = 1.0 / a[col * n + col];
        for k in 0..n {
            a[col * n + k] *= p;
            inv[col * n + k] *= p;
        }
        for r in 0..n {
            if r == col {
                continue;
            }
            let f = a[r * n + col];
            if f == 0.0 {
                continue;
            }
            for k in 0..n {
                a[r * n + k] -= f * a[col * n + k];
                inv[r * n + k] -= f * inv[col * n + k];
            }
        }
    }
    a.copy_from_slice(&inv);
    Ok(())
}

/// `c = a · b` for row-major `a` (`n × k`) and `b` (`k × m`).
pub fn mul(a: &[f64], b: &[f64], n: usize, k: usize, m: usize) -> Vec<f64> {
    let mut c = vec![0.0; n * m];
    for i in 0..n {
        for j in 0..k {
            let x = a[i * k + j];
            if x == 0.0 {
                continue;
            }
            for l in 0..m {
                c[i * m + l] += x * b[j * m + l];
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverts_and_reports_a_dependent_row() {
        let mut a = vec![4.0, 1.0, 0.0, 1.0, 3.0, 1.0, 0.0, 1.0, 2.0];
        let orig = a.clone();
        invert(&mut a, 3).unwrap();
        let i = mul(&orig, &a, 3, 3, 3);
        for r in 0..3 {
            for c in 0..3 {
                let want = if r == c { 1.0 } else { 0.0 };
                assert!((i[r * 3 + c] - want).abs() < 1e-12);
            }
        }
        // Row 2 = row 0 + row 1.
        let mut s = vec![1.0, 2.0, 0.0, 0.0, 1.0, 1.0, 1.0, 3.0, 1.0];
        assert!(invert(&mut s, 3).is_err());
    }
}
