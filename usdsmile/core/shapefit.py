"""Blend-shape weights that reproduce key-point motion: bounded least squares with symmetry and
sparsity terms (``usdsmile solve``; docs/arkit.md). Pure: numpy and scipy.

The model is exact for blend shapes: a key point bound to mesh vertices moves by the
weighted sum of its shapes' offsets, so the key points' motion is ``A @ w`` with one column
per channel (its key-point displacements at weight 1, in face-frame units divided by the
face size ES). The weights minimise::

    |A w - t|^2  +  symmetry * sum over (left, right) pairs (w_left - w_right)^2
                 +  sparsity * sum(w)  +  ridge * |w|^2,      0 <= w <= 1

``t`` is the target motion (ES). With ``w >= 0`` the L1 norm is ``sum(w)``, linear, so the
whole objective is a convex quadratic ``w'Mw - 2 b'w`` over the box; with ``M = L L'``
(Cholesky; ``ridge`` keeps it positive definite) it is ``|L' w - L^-1 b|^2`` plus a constant,
which :func:`scipy.optimize.lsq_linear` minimises over the bounds exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: default weights of the terms (residual in ES^2): a left/right weight difference of 0.1
#: costs as much as 0.003 ES of key-point error; each unit of weight as 0.0032 ES^2 / 2.
SYMMETRY = 1e-5
SPARSITY = 1e-5
RIDGE = 1e-9


@dataclass(frozen=True)
class Fit:
    weights: np.ndarray  # (c,) in [0, 1]
    motion: np.ndarray  # (m,) A @ weights, ES
    residual: np.ndarray  # (m,) motion - target, ES
    cost: float
    status: int


def solve(a: np.ndarray, target: np.ndarray, *, pairs: list[tuple[int, int]] = (),
          symmetry: float = SYMMETRY, sparsity: float = SPARSITY, ridge: float = RIDGE,
          upper: float = 1.0) -> Fit:
    """Weights in [0, ``upper``] of the columns of ``a`` (m, c) reproducing ``target`` (m,),
    with the symmetry term over ``pairs`` (column index pairs) and the L1 sparsity term."""
    from scipy.linalg import cho_factor, solve_triangular
    from scipy.optimize import lsq_linear

    a = np.asarray(a, dtype=np.float64)
    t = np.asarray(target, dtype=np.float64).reshape(-1)
    c = a.shape[1]
    if c == 0:
        return Fit(np.zeros(0), np.zeros_like(t), -t, float(t @ t), 0)
    m = a.T @ a + ridge * np.eye(c)
    for i, j in pairs:
        m[i, i] += symmetry
        m[j, j] += symmetry
        m[i, j] -= symmetry
        m[j, i] -= symmetry
    b = a.T @ t - 0.5 * sparsity * np.ones(c)
    low, _ = cho_factor(m, lower=True)
    l = np.tril(low)
    rhs = solve_triangular(l, b, lower=True)
    res = lsq_linear(l.T, rhs, bounds=(0.0, upper), method="bvls", tol=1e-14, max_iter=10 * c + 100)
    w = np.clip(res.x, 0.0, upper)
    motion = a @ w
    r = motion - t
    sym = sum((w[i] - w[j]) ** 2 for i, j in pairs)
    cost = float(r @ r + symmetry * sym + sparsity * w.sum() + ridge * w @ w)
    return Fit(w, motion, r, cost, int(res.status))
