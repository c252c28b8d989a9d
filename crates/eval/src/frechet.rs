//! Frechet distance between Gaussian fits of two feature sets (the FID formula; FPD and FDD
//! use it).
//!
//! Rows of `d` features in ([`FeatureRows`], accumulated clip by clip in [`Moments`]), a
//! [`Gaussian`] fit each (mean, covariance with the unbiased `N - 1` denominator), then
//!
//! `FD = |mu1 - mu2|^2 + tr S1 + tr S2 - 2 tr sqrt(S1 S2)`.
//!
//! `tr sqrt(S1 S2)` equals `tr sqrt(S1^1/2 S2 S1^1/2)`, and that matrix is symmetric positive
//! semi-definite, so both square roots come from a symmetric eigendecomposition
//! (`nalgebra::SymmetricEigen`): `S1^1/2 = V diag(sqrt(max(l, 0))) V^T`, then the trace is
//! `sum sqrt(max(l', 0))` over the eigenvalues `l'` of `S1^1/2 S2 S1^1/2`. Negative
//! eigenvalues are clamped to 0, and so are positive ones at the round-off level
//! (`l <= dim * eps * max|l|`, numpy's `matrix_rank` tolerance): rank-deficient covariances
//! (the always-zero root of root-relative poses, strongly correlated joints) would otherwise
//! add `sqrt(round-off)` ~ 1e-8 per null direction. The result is real and, up to
//! round-off, >= 0.
//! Arithmetic is f64 throughout.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::error::MetricError;

/// Rows accumulated for a covariance in chunks of this many (bounds the temporary matrix).
const CHUNK_ROWS: usize = 4096;

/// A set of feature vectors of one dimension, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureRows {
    dim: usize,
    values: Vec<f64>,
}

impl FeatureRows {
    /// An empty set of `dim`-dimensional rows.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            values: Vec::new(),
        }
    }

    /// From row-major values.
    ///
    /// # Panics
    /// If `values.len()` is not a multiple of `dim` (a programming error).
    pub fn from_values(dim: usize, values: Vec<f64>) -> Self {
        assert!(
            dim > 0 && values.len().is_multiple_of(dim),
            "whole rows of `dim`"
        );
        Self { dim, values }
    }

    /// Appends one row.
    ///
    /// # Panics
    /// If `row.len() != dim`.
    pub fn push(&mut self, row: &[f64]) {
        assert_eq!(row.len(), self.dim, "row of the set's dimension");
        self.values.extend_from_slice(row);
    }

    /// Appends every row of `other` (same dimension).
    pub fn extend(&mut self, other: &FeatureRows) {
        assert_eq!(other.dim, self.dim, "rows of the set's dimension");
        self.values.extend_from_slice(&other.values);
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn len(&self) -> usize {
        self.values.len().checked_div(self.dim).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.dim..(i + 1) * self.dim]
    }

    pub fn rows(&self) -> impl Iterator<Item = &[f64]> {
        self.values.chunks_exact(self.dim.max(1))
    }
}

/// A Gaussian fit of a feature set.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    pub mean: DVector<f64>,
    /// Covariance with the unbiased `N - 1` denominator (numpy `np.cov(x, rowvar=False)`).
    pub cov: DMatrix<f64>,
}

impl Gaussian {
    /// Mean and covariance of `rows`; needs at least two finite rows.
    pub fn fit(metric: &'static str, rows: &FeatureRows) -> Result<Gaussian, MetricError> {
        let mut m = Moments::new(rows.dim());
        m.add(rows);
        m.gaussian(metric)
    }

    /// The Gaussian of the affinely standardised features `(x - shift) / scale` (per
    /// dimension): mean `(mu - shift) / scale`, covariance `S_ij / (scale_i scale_j)`.
    pub fn standardised(&self, shift: &[f64], scale: &[f64]) -> Gaussian {
        let d = self.mean.len();
        Gaussian {
            mean: DVector::from_fn(d, |i, _| (self.mean[i] - shift[i]) / scale[i]),
            cov: DMatrix::from_fn(d, d, |i, j| self.cov[(i, j)] / (scale[i] * scale[j])),
        }
    }
}

/// Running count, mean and scatter matrix (sum of centred outer products) of feature rows,
/// merged chunk by chunk with the pairwise update of Chan, Golub & LeVeque
/// (`M = Ma + Mb + d d^T na nb / n`, `d = mean_b - mean_a`), so a set is fitted clip by clip
/// without holding all its rows, and as accurately as the two-pass formula.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    n: usize,
    mean: DVector<f64>,
    scatter: DMatrix<f64>,
    finite: bool,
}

impl Moments {
    pub fn new(dim: usize) -> Self {
        Self {
            n: 0,
            mean: DVector::zeros(dim),
            scatter: DMatrix::zeros(dim, dim),
            finite: true,
        }
    }

    /// Adds every row of `rows` (same dimension).
    pub fn add(&mut self, rows: &FeatureRows) {
        assert_eq!(
            rows.dim(),
            self.mean.len(),
            "rows of the accumulator's dimension"
        );
        let d = rows.dim();
        if rows.values.iter().any(|v| !v.is_finite()) {
            self.finite = false;
            return;
        }
        for start in (0..rows.len()).step_by(CHUNK_ROWS) {
            let end = (start + CHUNK_ROWS).min(rows.len());
            let nb = end - start;
            let mut x = DMatrix::<f64>::from_row_slice(nb, d, &rows.values[start * d..end * d]);
            let mean_b = DVector::from_fn(d, |j, _| x.column(j).sum() / nb as f64);
            for mut row in x.row_iter_mut() {
                row -= mean_b.transpose();
            }
            let scatter_b = x.tr_mul(&x);
            let (na, n) = (self.n as f64, (self.n + nb) as f64);
            let delta = &mean_b - &self.mean;
            self.scatter += scatter_b + &delta * delta.transpose() * (na * nb as f64 / n);
            self.mean += delta * (nb as f64 / n);
            self.n += nb;
        }
    }

    pub fn count(&self) -> usize {
        self.n
    }

    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// Per-dimension population standard deviation (denominator `N`).
    pub fn population_std(&self) -> Vec<f64> {
        let n = self.n.max(1) as f64;
        (0..self.mean.len())
            .map(|i| (self.scatter[(i, i)] / n).max(0.0).sqrt())
            .collect()
    }

    /// The Gaussian fit (covariance with `N - 1`); needs two or more finite rows.
    pub fn gaussian(&self, metric: &'static str) -> Result<Gaussian, MetricError> {
        if !self.finite {
            return Err(MetricError::NonFinite { metric });
        }
        if self.n < 2 {
            return Err(MetricError::TooFew {
                metric,
                what: "feature rows",
                need: 2,
                got: self.n,
            });
        }
        Ok(Gaussian {
            mean: self.mean.clone(),
            cov: &self.scatter / (self.n - 1) as f64,
        })
    }
}

/// Eigenvalues of a symmetric matrix with everything at or below the round-off level set to 0:
/// `l <= dim * eps * max|l|` (numpy's `matrix_rank` tolerance), which also clamps negatives.
fn clamped_eigen(m: &DMatrix<f64>) -> SymmetricEigen<f64, nalgebra::Dyn> {
    let mut eig = SymmetricEigen::new(symmetrised(m));
    let max = eig.eigenvalues.amax();
    let tol = m.nrows() as f64 * f64::EPSILON * max;
    eig.eigenvalues
        .iter_mut()
        .for_each(|l| *l = if *l > tol { *l } else { 0.0 });
    eig
}

/// Symmetric square root `V diag(sqrt(l)) V^T` of a symmetric PSD matrix (eigenvalues
/// clamped by [`clamped_eigen`]).
fn symmetric_sqrt(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = clamped_eigen(m);
    let roots = eig.eigenvalues.map(f64::sqrt);
    &eig.eigenvectors * DMatrix::from_diagonal(&roots) * eig.eigenvectors.transpose()
}

/// `(m + m^T) / 2`: removes round-off asymmetry before a symmetric eigendecomposition.
fn symmetrised(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// `tr sqrt(S1 S2)` through the eigenvalues of `S1^1/2 S2 S1^1/2`, negatives clamped.
pub fn trace_sqrt_product(s1: &DMatrix<f64>, s2: &DMatrix<f64>) -> f64 {
    let r = symmetric_sqrt(s1);
    let m = &r * s2 * &r;
    clamped_eigen(&m).eigenvalues.iter().map(|l| l.sqrt()).sum()
}

/// Frechet distance between two Gaussians (see the module docs). Unit: the squared unit of
/// the features. Lower is closer.
pub fn frechet_distance(
    metric: &'static str,
    a: &Gaussian,
    b: &Gaussian,
) -> Result<f64, MetricError> {
    if a.mean.len() != b.mean.len() {
        return Err(MetricError::Dimension {
            metric,
            a: a.mean.len(),
            b: b.mean.len(),
        });
    }
    let diff = (&a.mean - &b.mean).norm_squared();
    let fd = diff + a.cov.trace() + b.cov.trace() - 2.0 * trace_sqrt_product(&a.cov, &b.cov);
    Ok(fd)
}

/// Frechet distance between the Gaussian fits of two feature sets.
pub fn frechet_distance_sets(
    metric: &'static str,
    a: &FeatureRows,
    b: &FeatureRows,
) -> Result<f64, MetricError> {
    if a.dim() != b.dim() {
        return Err(MetricError::Dimension {
            metric,
            a: a.dim(),
            b: b.dim(),
        });
    }
    frechet_distance(
        metric,
        &Gaussian::fit(metric, a)?,
        &Gaussian::fit(metric, b)?,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(dim: usize, v: &[f64]) -> FeatureRows {
        FeatureRows::from_values(dim, v.to_vec())
    }

    #[test]
    fn covariance_uses_n_minus_one() {
        // x = [0, 2]: mean 1, unbiased variance ((1)^2 + (1)^2) / 1 = 2.
        let g = Gaussian::fit("t", &rows(1, &[0.0, 2.0])).unwrap();
        assert!((g.mean[0] - 1.0).abs() < 1e-15);
        assert!((g.cov[(0, 0)] - 2.0).abs() < 1e-15);
    }

    #[test]
    fn chunked_covariance_equals_one_pass() {
        // More rows than one chunk: the chunked sum must equal the direct formula.
        let n = CHUNK_ROWS + 37;
        let v: Vec<f64> = (0..n * 2)
            .map(|i| ((i * 7919) % 1000) as f64 / 100.0)
            .collect();
        let g = Gaussian::fit("t", &rows(2, &v)).unwrap();
        let (mx, my) = (
            (0..n).map(|i| v[2 * i]).sum::<f64>() / n as f64,
            (0..n).map(|i| v[2 * i + 1]).sum::<f64>() / n as f64,
        );
        let cxy = (0..n)
            .map(|i| (v[2 * i] - mx) * (v[2 * i + 1] - my))
            .sum::<f64>()
            / (n - 1) as f64;
        assert!((g.cov[(0, 1)] - cxy).abs() < 1e-10 * cxy.abs().max(1.0));
    }

    #[test]
    fn moments_merge_like_one_pass_and_standardise_like_the_rows() {
        let v: Vec<f64> = (0..3 * 50)
            .map(|i| ((i * 2654435761usize) % 977) as f64 / 97.0 + (i % 3) as f64 * 5.0)
            .collect();
        let whole = Gaussian::fit("t", &rows(3, &v)).unwrap();
        let mut parts = Moments::new(3);
        for chunk in [&v[..3 * 7], &v[3 * 7..3 * 31], &v[3 * 31..]] {
            parts.add(&rows(3, chunk));
        }
        let merged = parts.gaussian("t").unwrap();
        assert!((&merged.mean - &whole.mean).amax() < 1e-12);
        assert!((&merged.cov - &whole.cov).amax() < 1e-10);
        // Standardising the fit equals fitting the standardised rows.
        let (shift, scale) = ([1.0, -2.0, 0.5], [2.0, 0.5, 4.0]);
        let std_rows: Vec<f64> = v
            .iter()
            .enumerate()
            .map(|(i, x)| (x - shift[i % 3]) / scale[i % 3])
            .collect();
        let direct = Gaussian::fit("t", &rows(3, &std_rows)).unwrap();
        let via = whole.standardised(&shift, &scale);
        assert!((&direct.mean - &via.mean).amax() < 1e-12);
        assert!((&direct.cov - &via.cov).amax() < 1e-10);
        let pop = parts.population_std();
        assert!((pop[0] - (whole.cov[(0, 0)] * 49.0 / 50.0).sqrt()).abs() < 1e-10);
    }

    #[test]
    fn non_finite_rows_are_an_error() {
        let err = Gaussian::fit("FPD", &rows(1, &[0.0, f64::NAN, 1.0])).unwrap_err();
        assert!(matches!(err, MetricError::NonFinite { metric: "FPD" }));
    }

    #[test]
    fn one_row_is_an_error() {
        let err = Gaussian::fit("FPD", &rows(2, &[1.0, 2.0])).unwrap_err();
        assert!(err.to_string().contains("FPD"), "{err}");
    }

    #[test]
    fn dimension_mismatch_is_an_error() {
        let err =
            frechet_distance_sets("FDD", &rows(1, &[0.0, 1.0]), &rows(2, &[0.0; 4])).unwrap_err();
        assert!(matches!(err, MetricError::Dimension { a: 1, b: 2, .. }));
    }
}
