#!/usr/bin/env python3
"""Golden values for dyad-eval's Frechet distance (crates/eval/tests/frechet_golden.rs).

Writes crates/eval/tests/fixtures/frechet_golden.json: for each case two random feature sets
(rows x dims, stored in full so the Rust test needs no random generator and no Python) and the
Frechet distance of their Gaussian fits,

    FD = |mu1 - mu2|^2 + tr S1 + tr S2 - 2 tr sqrt(S1 S2),

with covariances from numpy (np.cov, rowvar=False: denominator N - 1). The reference takes
tr sqrt(S1 S2) by an independent route from the Rust code: the (real parts of the) eigenvalues
of the non-symmetric product S1 @ S2 from scipy.linalg.eigvals, clamped at 0, square roots
summed. (The Rust code uses a symmetric eigendecomposition of S1^1/2 S2 S1^1/2.) For
full-rank cases the script also checks that scipy.linalg.sqrtm (the usual FID code) agrees.

Cases include rank-deficient covariances: fewer rows than dimensions, a constant column, and
a column that is a linear combination of others.

Run: python3 tools/frechet_golden.py   (numpy, scipy; made with numpy 2.4.6, scipy 1.17.1)
"""

import json
import pathlib

import numpy as np
import scipy
import scipy.linalg

OUT = pathlib.Path(__file__).resolve().parent.parent / "crates/eval/tests/fixtures/frechet_golden.json"


def fd_eig(x, y):
    mu1, mu2 = x.mean(axis=0), y.mean(axis=0)
    s1 = np.atleast_2d(np.cov(x, rowvar=False))
    s2 = np.atleast_2d(np.cov(y, rowvar=False))
    ev = scipy.linalg.eigvals(s1 @ s2)
    tr_sqrt = np.sqrt(np.clip(ev.real, 0.0, None)).sum()
    return float(((mu1 - mu2) ** 2).sum() + np.trace(s1) + np.trace(s2) - 2.0 * tr_sqrt), s1, s2


def fd_sqrtm(x, y):
    mu1, mu2 = x.mean(axis=0), y.mean(axis=0)
    s1 = np.atleast_2d(np.cov(x, rowvar=False))
    s2 = np.atleast_2d(np.cov(y, rowvar=False))
    covmean = scipy.linalg.sqrtm(s1 @ s2).real
    return float(((mu1 - mu2) ** 2).sum() + np.trace(s1) + np.trace(s2) - 2.0 * np.trace(covmean))


def main():
    rng = np.random.default_rng(20250312)
    cases = []

    def add(name, x, y, rank_deficient):
        fd, s1, s2 = fd_eig(x, y)
        if not rank_deficient:
            alt = fd_sqrtm(x, y)
            assert abs(alt - fd) <= 1e-8 * max(1.0, abs(fd)), (name, alt, fd)
        cases.append({
            "name": name,
            "dim": int(x.shape[1]),
            "a": x.ravel().tolist(),
            "b": y.ravel().tolist(),
            "rank_a": int(np.linalg.matrix_rank(s1)),
            "rank_b": int(np.linalg.matrix_rank(s2)),
            "fd": fd,
        })

    # Full rank, different means and correlated covariances.
    x = rng.normal(size=(60, 4))
    y = rng.normal(size=(80, 4)) @ rng.normal(size=(4, 4)) + 0.7
    add("full_rank_4d", x, y, False)

    x = rng.normal(size=(120, 12)) * rng.uniform(0.1, 2.0, size=12)
    y = rng.normal(size=(100, 12)) @ (np.eye(12) + 0.3 * rng.normal(size=(12, 12))) - 0.2
    add("full_rank_12d", x, y, False)

    x = rng.normal(size=(40, 1))
    y = 3.0 * rng.normal(size=(30, 1)) + 1.0
    add("one_dimensional", x, y, False)

    # Rank-deficient: fewer samples than dimensions (rank <= n - 1).
    x = rng.normal(size=(5, 9))
    y = rng.normal(size=(7, 9)) + 0.5
    add("fewer_rows_than_dims", x, y, True)

    # A constant column (like the root of root-relative poses) in both sets.
    x = rng.normal(size=(50, 6))
    y = rng.normal(size=(70, 6)) * 1.5
    x[:, 2] = 0.0
    y[:, 2] = 0.0
    add("constant_column", x, y, True)

    # A column that is a linear combination of two others, in one set only.
    x = rng.normal(size=(90, 5))
    x[:, 4] = 0.5 * x[:, 0] - 2.0 * x[:, 1]
    y = rng.normal(size=(90, 5)) @ rng.normal(size=(5, 5))
    add("linear_combination", x, y, True)

    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "made_by": "tools/frechet_golden.py",
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "cases": cases,
    }) + "\n")
    for c in cases:
        print(f"{c['name']:>22}: dim {c['dim']:>2}, ranks {c['rank_a']}/{c['rank_b']}, FD {c['fd']:.12g}")


if __name__ == "__main__":
    main()
