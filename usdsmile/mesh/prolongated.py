"""A deformation basis kept as the prolongation of a coarse one: ``W = D P A``.

The proxy solve (:mod:`usdsmile.mesh.proxysolve`) finds the basis of a large mesh as
coarse weights ``A`` (m, k) on a decimated proxy, prolongated to the mesh by ``P`` (n, m:
each mesh point a barycentric combination of at most three proxy points) with the static
rows zeroed (``D``).  Kept in that form the basis is ~3x smaller than the dense (n, k)
matrix (the cache entry of a 996,323-point face with 18 handles and a 40,771-point proxy:
27.8 MB instead of 72.7 MB of float32 weights, which is what a first transfer writes and
a further one reads), and applying it is one small product ``A d`` (m, 3) and three row
gathers from it (from an array of ~1 MB).

``rows`` overrides a few rows exactly: each single-vertex handle's row is ``e_j / w`` (as
``cache._as_stored`` does for a dense basis), so that handle still moves exactly through
float32 storage.  ``weights`` materialises the dense matrix for a caller that asks for it
(tests, the fold bounds of a cold build: one scipy sparse product, on the path that
already loads scipy); ``take`` gives rows without it.  Otherwise pure numpy.
"""

from __future__ import annotations

import numpy as np

from usdsmile.mesh.deform import DeformationBasis, exact_handle_rows


class ProlongatedBasis(DeformationBasis):
    """A :class:`usdsmile.mesh.deform.DeformationBasis` stored as ``D P A`` (module doc).

    index (3, n) int32 and bary (3, n) (row j: every point's j-th proxy point and its weight;
    zero weights: static or unused points), coarse (m, k) float32 or float64, exact_rows (r,)
    int64 sorted with exact_values (r, k)."""

    def __init__(self, index, bary, coarse, exact_rows, exact_values, static, method: str, key: str = ""):
        index = np.ascontiguousarray(index, dtype=np.int32)
        bary = np.ascontiguousarray(bary, dtype=np.float32 if np.asarray(bary).dtype == np.float32 else np.float64)
        coarse = np.asarray(coarse)
        coarse = np.ascontiguousarray(coarse, dtype=np.float32 if coarse.dtype == np.float32 else np.float64)
        exact_rows = np.ascontiguousarray(exact_rows, dtype=np.int64).reshape(-1)
        exact_values = np.ascontiguousarray(exact_values, dtype=coarse.dtype).reshape(len(exact_rows), coarse.shape[1])
        static = np.asarray(static, dtype=bool)
        n = index.shape[1] if index.ndim == 2 else -1
        if (index.shape != (3, n) or bary.shape != (3, n) or coarse.ndim != 2 or static.shape != (n,)
                or (n and (index.min() < 0 or index.max() >= max(len(coarse), 1)))):
            raise ValueError(f"a prolongated basis needs index/bary (3, n), coarse (m, k) and static (n,); "
                             f"got {index.shape}, {bary.shape}, {coarse.shape}, {static.shape}")
        if len(exact_rows) and (exact_rows.min() < 0 or exact_rows.max() >= n):
            raise ValueError("exact rows out of range")
        for a in (bary, coarse, exact_values):
            if not np.all(np.isfinite(a)):
                raise ValueError("deformation weights hold NaN or inf")
        for name, a in (("index", index), ("bary", bary), ("coarse", coarse), ("exact_rows", exact_rows),
                        ("exact_values", exact_values), ("static", static)):
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        object.__setattr__(self, "method", method)
        object.__setattr__(self, "key", key)

    @classmethod
    def from_prolongation(cls, p_mat, coarse_weights, free, static, method: str, key: str = "") -> "ProlongatedBasis":
        """From a (n, m) csr ``p_mat`` with at most three entries a row, (m, k) coarse weights
        and the (n,) free mask (rows of non-free points are zero)."""
        p = p_mat.tocsr()
        n = p.shape[0]
        counts = np.diff(p.indptr)
        if n and counts.max() > 3:
            raise ValueError("a prolongation row has more than three entries")
        index = np.zeros((3, n), dtype=np.int32)
        bary = np.zeros((3, n), dtype=np.float64)
        slot = np.arange(len(p.indices)) - np.repeat(p.indptr[:-1], counts)
        row = np.repeat(np.arange(n), counts)
        index[slot, row] = p.indices
        bary[slot, row] = p.data
        bary[:, ~np.asarray(free, dtype=bool)] = 0.0
        return cls(index, bary, coarse_weights, np.zeros(0, np.int64), np.zeros((0, np.shape(coarse_weights)[1])),
                   static, method, key)

    def __repr__(self) -> str:
        return (f"ProlongatedBasis(n={self.n_vertices}, k={self.n_handles}, coarse={len(self.coarse)}, "
                f"method={self.method!r}, key={self.key!r})")

    # ------------------------------------------------------------------ the basis API

    @property
    def weights(self) -> np.ndarray:
        """The dense (n, k) float64 matrix (materialised on first use, then kept)."""
        dense = self.__dict__.get("_dense")
        if dense is None:
            from scipy import sparse

            n = self.n_vertices
            p = sparse.csr_matrix((self.bary.T.reshape(-1).astype(np.float64), self.index.T.reshape(-1),
                                   np.arange(0, 3 * n + 1, 3)), shape=(n, len(self.coarse)))
            dense = np.asarray(p @ self.coarse.astype(np.float64))
            if len(self.exact_rows):
                dense[self.exact_rows] = self.exact_values
            dense.flags.writeable = False
            object.__setattr__(self, "_dense", dense)
        return dense

    @property
    def n_handles(self) -> int:
        return int(self.coarse.shape[1])

    def take(self, rows) -> np.ndarray:
        """Rows ``rows`` of the dense matrix, (len(rows), k) float64: the weights ``apply``
        uses (float64 products of the stored factors)."""
        rows = np.asarray(rows, dtype=np.int64)
        idx, b = self.index[:, rows], self.bary[:, rows].astype(np.float64)
        out = b[0, :, None] * self.coarse[idx[0]]
        out += b[1, :, None] * self.coarse[idx[1]]
        out += b[2, :, None] * self.coarse[idx[2]]
        if len(self.exact_rows):
            where = np.searchsorted(self.exact_rows, rows)
            hit = (where < len(self.exact_rows)) & (self.exact_rows[np.minimum(where, len(self.exact_rows) - 1)] == rows)
            out[hit] = self.exact_values[where[hit]]
        return out

    def _product(self, d: np.ndarray) -> np.ndarray:
        """``D P (A d)``: the small product first, then three gathers from it."""
        from usdsmile.mesh.solvers import _serial_blas

        with _serial_blas():  # (m, k) x (k, 3): a thread pool would only add its start-up
            y = self.coarse.astype(np.float64) @ d
        out = np.take(y, self.index[0], axis=0)
        out *= self.bary[0, :, None]
        part = np.empty_like(out)
        for j in (1, 2):
            np.take(y, self.index[j], axis=0, out=part)
            part *= self.bary[j, :, None]
            out += part
        if len(self.exact_rows):
            out[self.exact_rows] = self.exact_values.astype(np.float64) @ d
        return out

    def stored(self, c_rows: tuple, key: str) -> "ProlongatedBasis":
        """This basis as the cache keeps it: float32 factors, and each single-vertex handle's
        row exactly ``e_j / w`` (c_rows: the handles' (rows, cols, vals, k) arrays)."""
        er, ev = exact_handle_rows(lambda v: self.take([v])[0], c_rows)
        return ProlongatedBasis(self.index, self.bary.astype(np.float32), self.coarse.astype(np.float32), er, ev,
                                self.static, self.method, key)

    def arrays(self) -> dict:
        """The arrays the cache stores."""
        return {"index": self.index, "bary": self.bary, "coarse": self.coarse, "exact_rows": self.exact_rows,
                "exact_values": self.exact_values}
