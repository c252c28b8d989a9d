//! The Frechet distance on hand-computed cases and against scipy.
//!
//! Golden values: `tools/frechet_golden.py` (numpy/scipy; the version numbers are in the
//! fixture) wrote `fixtures/frechet_golden.json` with the input sets in full and the distance
//! computed from the eigenvalues of the non-symmetric `S1 @ S2` (an independent route from
//! ours). No Python is needed to run this test.

use dyad_eval::frechet::{FeatureRows, Gaussian, frechet_distance, frechet_distance_sets};
use nalgebra::{DMatrix, DVector};
use serde_json::Value;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-12)
}

#[test]
fn identical_sets_give_zero() {
    let v: Vec<f64> = (0..200).map(|i| ((i * 37 % 101) as f64).sin()).collect();
    let a = FeatureRows::from_values(4, v);
    let fd = frechet_distance_sets("t", &a, &a.clone()).unwrap();
    assert!(fd.abs() < 1e-10, "{fd}");
}

#[test]
fn diagonal_gaussians_match_the_closed_form() {
    // FD = |mu1 - mu2|^2 + sum (sqrt(a_i) - sqrt(b_i))^2 for diagonal covariances.
    let (a, b) = ([1.0, 4.0, 0.25], [9.0, 1.0, 0.25]);
    let g1 = Gaussian {
        mean: DVector::from_vec(vec![0.0, 1.0, 2.0]),
        cov: DMatrix::from_diagonal(&DVector::from_vec(a.to_vec())),
    };
    let g2 = Gaussian {
        mean: DVector::from_vec(vec![1.0, 1.0, 0.0]),
        cov: DMatrix::from_diagonal(&DVector::from_vec(b.to_vec())),
    };
    // |mu|^2 = 1 + 0 + 4 = 5; (1-3)^2 + (2-1)^2 + 0 = 5.
    let fd = frechet_distance("t", &g1, &g2).unwrap();
    assert!((fd - 10.0).abs() < 1e-12, "{fd}");
}

#[test]
fn non_commuting_2d_gaussians_match_the_closed_form() {
    // For 2x2 SPD matrices, tr sqrt(S1 S2) = sqrt(tr(S1 S2) + 2 sqrt(det(S1 S2))).
    let s1 = DMatrix::<f64>::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0]);
    let s2 = DMatrix::<f64>::from_row_slice(2, 2, &[1.0, -0.3, -0.3, 3.0]);
    let p = &s1 * &s2;
    let tr_sqrt = (p.trace() + 2.0 * p.determinant().sqrt()).sqrt();
    let mu = DVector::from_vec(vec![0.3, -0.4]);
    let expected = 0.25 + s1.trace() + s2.trace() - 2.0 * tr_sqrt;
    let g1 = Gaussian {
        mean: mu.clone(),
        cov: s1,
    };
    let g2 = Gaussian {
        mean: DVector::zeros(2),
        cov: s2,
    };
    let fd = frechet_distance("t", &g1, &g2).unwrap();
    assert!(rel(fd, expected) < 1e-12, "{fd} vs {expected}");
}

#[test]
fn matches_scipy_on_random_and_rank_deficient_sets() {
    let fixture: Value = serde_json::from_str(include_str!("fixtures/frechet_golden.json"))
        .expect("the committed fixture is valid JSON");
    let floats = |v: &Value| -> Vec<f64> {
        v.as_array()
            .expect("array")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect()
    };
    let cases = fixture["cases"].as_array().expect("cases");
    assert!(cases.len() >= 6);
    let mut rank_deficient = 0;
    for c in cases {
        let dim = c["dim"].as_u64().unwrap() as usize;
        let a = FeatureRows::from_values(dim, floats(&c["a"]));
        let b = FeatureRows::from_values(dim, floats(&c["b"]));
        let want = c["fd"].as_f64().unwrap();
        let got = frechet_distance_sets("t", &a, &b).unwrap();
        let name = c["name"].as_str().unwrap();
        assert!(rel(got, want) < 1e-6, "{name}: {got} vs scipy {want}");
        if c["rank_a"].as_u64().unwrap() < dim as u64 || c["rank_b"].as_u64().unwrap() < dim as u64
        {
            rank_deficient += 1;
        }
    }
    assert!(
        rank_deficient >= 3,
        "the fixture covers rank-deficient sets"
    );
}
