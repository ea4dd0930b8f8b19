"""The solves behind a deformation basis: the constrained biharmonic solve, direct on the
mesh or on its Loop-subdivision ancestor with prolongation, and OpenBLAS pinning.
"""

from __future__ import annotations

import ctypes
from contextlib import contextmanager

import numpy as np

from usdsmile.core.lazy import LazyModule
from usdsmile.mesh import settings
from usdsmile.mesh.operators import _biharmonic_system, cotangent_laplacian
from usdsmile.mesh.subdivision import loop_parent, loop_subdivision_matrix

sparse = LazyModule("scipy.sparse")
splinalg = LazyModule("scipy.sparse.linalg")


@contextmanager
def _serial_blas():
    """OpenBLAS single-threaded for the duration (SuperLU's supernode kernels are tiny: on the
    2-core bench machine under load, threaded OpenBLAS made the 27k-vertex factorisation and
    solve 2.5 s instead of 1.0 s).  A no-op where the library or /proc is not found."""
    libs = []
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.lower() and "/" in line}
        for path in sorted(paths):
            lib = ctypes.CDLL(path)
            for name in ("scipy_openblas{}", "scipy_openblas{}64_", "openblas{}"):
                get = getattr(lib, name.format("_get_num_threads"), None)
                put = getattr(lib, name.format("_set_num_threads"), None)
                if get is not None and put is not None:
                    get.restype = ctypes.c_int
                    put.argtypes = [ctypes.c_int]
                    libs.append((put, int(get())))
                    break
    except (OSError, ValueError, IndexError):
        pass
    for put, _ in libs:
        put(1)
    try:
        yield
    finally:
        for put, count in libs:
            put(count)


def _solve_constrained(q: sparse.spmatrix, c: sparse.spmatrix) -> np.ndarray:
    """min a^T q a subject to c a = I_k, for each of the k columns; returns (m, k)."""
    # q is symmetric positive definite: no pivoting (DiagPivotThresh=0 is 5x faster and
    # fills less than threshold pivoting, measured on a 110k-vertex face)
    ct = c.T.toarray()
    with _serial_blas():
        lu = splinalg.splu(sparse.csc_matrix(q), permc_spec="MMD_AT_PLUS_A",
                           options={"SymmetricMode": True, "DiagPivotThresh": 0.0})
        x = lu.solve(ct)
    s = c @ x
    s = 0.5 * (s + s.T)
    cond = np.linalg.cond(s)
    if not np.isfinite(cond) or cond > 1e12:
        raise ValueError(
            "handle constraints are dependent (two handles bound to the same vertices, "
            "or a handle whose vertices are all static)")
    a = np.linalg.solve(s, x.T).T  # x s^-1 (s symmetric)
    # one step of iterative refinement of the constraints
    r = np.eye(c.shape[0]) - c @ a
    a += x @ np.linalg.solve(s, r)
    return a


def _loop_hierarchy(triangles: np.ndarray, n: int, target: int
                    ) -> tuple[list[sparse.csr_matrix], np.ndarray, int] | None:
    """Loop subdivision matrices from the mesh down to its finest ancestor of <= target vertices.

    Returns ``([S_L (n, n_L-1), ..., S_1 (n_1, n_0)], ancestor triangles, n_0)``, finest first,
    or None when the mesh is not (combinatorially) a ``meshops.loop_subdivide`` result that
    deep (or is already small).
    """
    mats: list[sparse.csr_matrix] = []
    tris, count = triangles, n
    while count > target:
        parent = loop_parent(tris, count)
        if parent is None:
            return None
        tris, coarse = parent
        mats.append(loop_subdivision_matrix(tris, coarse))
        count = coarse
    if not mats:
        return None
    return mats, tris, count


def _subdivision_levels(triangles: np.ndarray, n: int, target: int) -> list[sparse.csr_matrix] | None:
    """``[S_L, ..., S_1]`` of ``_loop_hierarchy`` (finest first), or None."""
    hierarchy = _loop_hierarchy(triangles, n, target)
    return None if hierarchy is None else hierarchy[0]


def _prolongate(levels: list[sparse.csr_matrix], coarse: np.ndarray) -> np.ndarray:
    """``S_L ... S_1 @ coarse`` (levels finest first)."""
    out = coarse
    for s_mat in reversed(levels):
        out = s_mat @ out
    return out


def _check_handles_movable(c: sparse.csr_matrix, free: np.ndarray) -> None:
    for j in range(c.shape[0]):
        row = c.indices[c.indptr[j]:c.indptr[j + 1]]
        vals = c.data[c.indptr[j]:c.indptr[j + 1]]
        if not np.any(free[row] & (vals != 0)):
            raise ValueError(f"handle {j} is bound only to static or unused vertices: it cannot move")


def _coarse_solve(pts: np.ndarray, c: sparse.csr_matrix, free: np.ndarray, hierarchy: tuple,
                  static_c: np.ndarray | None) -> tuple[np.ndarray, str]:
    """Biharmonic weights on the ancestor, prolongated: ``w = D S_L ... S_1 a``.

    The ancestor's geometry is the mesh's own first n0 vertices (they are the ancestor's
    vertices, moved by subdivision or by later edits: they sample the fine surface).  The
    handle constraints are the fine ones, ``C D S_L ... S_1 a = I``, so they hold exactly on
    the fine mesh; ancestor vertices static on the fine mesh (or, for the default mask, the
    ancestor's own default mask) are Dirichlet zeros, and D zeroes the fine static rows.
    """
    levels, tris_c, n0 = hierarchy
    if static_c is None:
        static_c = ~free[:n0]
    used_c = np.zeros(n0, dtype=bool)
    used_c[tris_c.reshape(-1)] = True
    free_c = used_c & ~static_c
    c_coarse = (c @ sparse.diags(free.astype(np.float64))).tocsr()
    for s_mat in levels:
        c_coarse = (c_coarse @ s_mat).tocsr()
    _check_handles_movable(c_coarse, free_c)
    q, idx = _biharmonic_system(pts[:n0], tris_c, free_c)
    a = _solve_constrained(q, c_coarse[:, idx])
    coarse = np.zeros((n0, a.shape[1]))
    coarse[idx] = a
    weights = _prolongate(levels, coarse)
    weights[~free] = 0.0
    return weights, f"coarse:{len(idx)}"


def _fine_solve(pts: np.ndarray, tris: np.ndarray, c: sparse.csr_matrix, free: np.ndarray,
                used: np.ndarray, reduced: bool | None) -> tuple[np.ndarray, str]:
    """The direct solve, or (``reduced``) the subdivision-Galerkin one, on the mesh itself."""
    n = len(pts)
    nfree = int(free.sum())
    levels = None
    if reduced or (reduced is None and nfree > settings.DIRECT_MAX_FREE):
        levels = _subdivision_levels(tris, n, settings.REDUCED_TARGET)
        if reduced and levels is None:
            raise ValueError("reduced=True needs a mesh made by meshops.loop_subdivide "
                             f"from a mesh of at most {settings.REDUCED_TARGET} vertices")
    if levels is None:
        q, idx = _biharmonic_system(pts, tris, free)
        a = _solve_constrained(q, c[:, idx])
        weights = np.zeros((n, c.shape[0]))
        weights[idx] = a
        return weights, "direct"
    stiffness, mass = cotangent_laplacian(pts, tris)
    mass_floor = 1e-12 * float(mass[used].mean())
    inv_mass = 1.0 / np.maximum(mass, mass_floor)
    half = sparse.diags(np.sqrt(inv_mass)) @ stiffness  # Q = half^T half
    dfree = sparse.diags(free.astype(np.float64))
    # Galerkin in the space of subdivision functions: w = D S_L ... S_1 a
    g = (half @ dfree).tocsr()
    q = (g.T @ g).tocsr()
    reg = sparse.diags(mass * free).tocsr()
    cq = (c @ dfree).tocsr()
    for s_mat in levels:
        st = s_mat.T.tocsr()
        q = (st @ q @ s_mat).tocsr()
        reg = (st @ reg @ s_mat).tocsr()
        cq = (cq @ s_mat).tocsr()
    live = np.nonzero(reg.diagonal() > 0)[0]
    q = q[live][:, live]
    reg = reg[live][:, live]
    cq = cq[:, live]
    alpha = settings.REGULARISER * float(q.diagonal().mean()) / max(float(reg.diagonal().mean()), 1e-300)
    a = _solve_constrained(q + alpha * reg, cq)
    coarse = np.zeros((levels[-1].shape[1], a.shape[1]))
    coarse[live] = a
    weights = _prolongate(levels, coarse) * free[:, None]
    return weights, f"subdivision:{len(live)}"
