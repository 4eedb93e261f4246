//! Ordinary linear least squares with the numbers a calibration report needs.
//!
//! `A x ≈ b` is solved by SVD after scaling every column of `A` to unit length (so the condition
//! number compares directions, not units: newtons next to kilograms). The result carries the
//! parameters, the residual standard deviation `sigma = sqrt(SSR / (n − p))`, the covariance
//! `sigma² (AᵀA)⁻¹`, the parameters' standard errors and the condition number.

use nalgebra::{DMatrix, DVector};

/// One solved linear regression.
#[derive(Debug, Clone)]
pub(crate) struct LinearFit {
    pub x: DVector<f64>,
    #[cfg_attr(not(test), allow(dead_code))]
    pub sigma: f64,
    pub covariance: DMatrix<f64>,
    pub condition_number: f64,
}

impl LinearFit {
    pub fn std_error(&self, i: usize) -> f64 {
        self.covariance[(i, i)].max(0.0).sqrt()
    }
}

/// Solves `a x ≈ b`. `None` when a column is zero or `a` is numerically rank-deficient (then the
/// condition number is reported by [`condition_number`]).
pub(crate) fn solve(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<LinearFit> {
    let (n, p) = a.shape();
    if n <= p {
        return None;
    }
    let scale = DVector::from_iterator(p, a.column_iter().map(|c| c.norm()));
    if scale.iter().any(|s| !s.is_finite() || *s <= 0.0) {
        return None;
    }
    let mut scaled = a.clone();
    for (j, mut col) in scaled.column_iter_mut().enumerate() {
        col /= scale[j];
    }
    let svd = scaled.svd(true, true);
    let s_max = svd.singular_values.max();
    let s_min = svd.singular_values.min();
    if s_min.is_nan() || s_min <= s_max * 1e-12 {
        return None;
    }
    let (u, v_t) = (svd.u.as_ref()?, svd.v_t.as_ref()?);
    let s_inv = DMatrix::from_diagonal(&svd.singular_values.map(|s| 1.0 / s));
    let x_scaled = v_t.transpose() * &s_inv * (u.transpose() * b);
    let x = x_scaled.component_div(&scale);
    let predicted = a * &x;
    let ssr = (b - &predicted).norm_squared();
    let sigma = (ssr / (n - p) as f64).sqrt();
    let cov_scaled = v_t.transpose() * &s_inv * &s_inv * v_t * (sigma * sigma);
    let inv_scale = DMatrix::from_diagonal(&scale.map(|s| 1.0 / s));
    let covariance = &inv_scale * cov_scaled * &inv_scale;
    Some(LinearFit {
        x,
        sigma,
        covariance,
        condition_number: s_max / s_min,
    })
}

/// The condition number of `a` after column scaling (infinite when a column is zero).
pub(crate) fn condition_number(a: &DMatrix<f64>) -> f64 {
    let mut scaled = a.clone();
    for mut col in scaled.column_iter_mut() {
        let n = col.norm();
        if n.is_nan() || n <= 0.0 {
            return f64::INFINITY;
        }
        col /= n;
    }
    let s = scaled.singular_values();
    let (max, min) = (s.max(), s.min());
    if min > 0.0 { max / min } else { f64::INFINITY }
}

/// Pearson correlation of two equally long series; 0 when either is constant.
pub(crate) fn correlation(measured: &[f64], predicted: &[f64]) -> f64 {
    let n = measured.len().min(predicted.len());
    if n < 2 {
        return 0.0;
    }
    let mean = |v: &[f64]| v[..n].iter().sum::<f64>() / n as f64;
    let (mm, mp) = (mean(measured), mean(predicted));
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (dx, dy) = (measured[i] - mm, predicted[i] - mp);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx > 0.0 && syy > 0.0 {
        sxy / (sxx * syy).sqrt()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_line_fit_matches_the_textbook_formulas() {
        // y = 1 + 2x with residuals +0.1, -0.1, -0.1, +0.1 at x = 0..3.
        let a = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
        let b = DVector::from_row_slice(&[1.1, 2.9, 4.9, 7.1]);
        let fit = solve(&a, &b).unwrap_or_else(|| panic!("solvable"));
        assert!((fit.x[0] - 1.0).abs() < 1e-12 && (fit.x[1] - 2.0).abs() < 1e-12);
        // SSR = 0.04, dof 2: sigma = sqrt(0.02).
        assert!((fit.sigma - 0.02f64.sqrt()).abs() < 1e-12);
        // Var(slope) = sigma² / Sxx, Sxx = 5.
        assert!((fit.std_error(1) - (0.02f64 / 5.0).sqrt()).abs() < 1e-12);
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rank_deficiency_is_refused() {
        let a = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, 3.0, 6.0]);
        let b = DVector::from_row_slice(&[1.0, 2.0, 3.0]);
        assert!(solve(&a, &b).is_none());
        assert!(condition_number(&a) > 1e12);
    }
}
