"""A direct-collocation NLP that is a sum over intervals, with its derivatives assembled from one interval's.

Every interval k of a transcribed cycle couples only its own node states s_k, s_k+1 and its controls z_k, so the
objective is sum_k f_k(w_k) and the constraints stack c_k(w_k), w_k = (s_k, s_k+1, z_k). CasADi, given the whole
cycle as one SX graph, derives the Lagrangian's Hessian of that graph (about 15 s for the 2140-interval duty cycle
with the thermal accumulator, every time a problem is posed); given it as a mapped MX call it evaluates the
Hessian several times slower per iteration. Here the gradient, the constraint Jacobian and the (upper triangular)
Hessian of the Lagrangian are derived once per interval model, symbolically, evaluated for all intervals of a
group by one mapped call, and summed into the whole problem's sparse matrices by constant sparse matrices. IPOPT
gets them as ``grad_f``, ``jac_g`` and ``hess_lag``: exact derivatives, posed in well under a second.

Intervals are grouped by model (e.g. by gear); all groups' models return constraint vectors of one length, so the
rows of interval k are k * nc .. k * nc + nc - 1. Linear rows A x may be appended (their Hessian is zero), and a
quadratic terminal term W (x_j - p)^2 on one variable, p the NLP's parameter. A few variables may be shared by
every interval (``n_shared``, e.g. design variables), appended to x: each interval model takes them as a further
input, and their gradient, Jacobian columns and Hessian entries are the sums over the intervals.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sps


@dataclass(frozen=True)
class IntervalDerivatives:
    """One interval model's value and derivative functions of w = (s0, s1, z) and its data q."""

    values: ca.Function  # (w, q) -> (f, c)
    gradient: ca.Function  # (w, q) -> df/dw
    jacobian: ca.Function  # (w, q) -> nonzeros of dc/dw
    hessian: ca.Function  # (w, q, lam, sigma) -> nonzeros of triu(d2(sigma f + lam' c)/dw2)
    jacobian_sparsity: ca.Sparsity
    hessian_sparsity: ca.Sparsity
    n_constraints: int


def interval_derivatives(model: ca.Function, nx: int, nz: int, nq: int, n_shared: int = 0) -> IntervalDerivatives:
    """Derive ``model`` (s0 (nx), s1 (nx), z (nz), q (nq)) -> (f, c) once, symbolically (SX); with ``n_shared``
    the model takes the shared variables v (n_shared) after q, and w = (s0, s1, z, v)."""
    s0, s1, z, q = ca.SX.sym("s0", nx), ca.SX.sym("s1", nx), ca.SX.sym("z", nz), ca.SX.sym("q", nq)
    v = ca.SX.sym("v", n_shared)
    f, c = model(s0, s1, z, q, v) if n_shared else model(s0, s1, z, q)
    w = ca.vertcat(s0, s1, z, v)
    lam, sigma = ca.SX.sym("lam", c.numel()), ca.SX.sym("sigma")
    J = ca.jacobian(c, w)
    H = ca.triu(ca.hessian(sigma * f + ca.dot(lam, c), w)[0])

    def nonzeros(M):
        return ca.vertcat(*[M.nz[i] for i in range(M.nnz())]) if M.nnz() else ca.SX(0, 1)

    return IntervalDerivatives(
        values=ca.Function("values", [w, q], [f, c]),
        gradient=ca.Function("gradient", [w, q], [ca.gradient(f, w)]),
        jacobian=ca.Function("blockjacobian", [w, q], [nonzeros(J)]),
        hessian=ca.Function("blockhessian", [w, q, lam, sigma], [nonzeros(H)]),
        jacobian_sparsity=J.sparsity(), hessian_sparsity=H.sparsity(), n_constraints=c.numel())


def _summed(n_rows: int, n_cols: int, rows: np.ndarray, cols: np.ndarray, values) -> ca.MX:
    """Sparse MX matrix whose entries are ``values`` placed at (rows, cols), repeated positions summed."""
    sp, where = ca.Sparsity.triplet(n_rows, n_cols, rows.tolist(), cols.tolist(), True)
    where = np.asarray(where)
    return ca.MX(sp, ca.mtimes(_selection(where, sp.nnz()).T, values))


def _dm(matrix: sps.spmatrix | np.ndarray) -> ca.DM:
    """A constant matrix as a DM, a sparse one through its compressed columns (CasADi's own layout: building a DM
    from a SciPy matrix or a large array element by element takes seconds on a long cycle)."""
    if not sps.issparse(matrix):
        dense = np.asarray(matrix, dtype=float)
        dense = dense.reshape(-1, 1) if dense.ndim == 1 else dense
        return ca.DM(ca.Sparsity.dense(*dense.shape), dense.ravel(order="F"))
    csc = sps.csc_matrix(matrix)
    csc.sum_duplicates()
    csc.sort_indices()
    sp = ca.Sparsity(csc.shape[0], csc.shape[1], csc.indptr.tolist(), csc.indices.tolist())
    return ca.DM(sp, csc.data.astype(float))


def _selection(rows: np.ndarray, n: int) -> ca.DM:
    """Constant matrix picking entries ``rows`` of a length-n vector."""
    return _dm(sps.csr_matrix((np.ones(len(rows)), (np.arange(len(rows)), rows)), shape=(len(rows), n)))


@dataclass
class SeparableNLP:
    """The assembled problem: ``nlp`` and ``derivatives`` for ``ca.nlpsol``, ``terms`` the objective per
    interval (x -> (1, N)), and the layout x = (s_0 .. s_N, z_0 .. z_N-1), each node's and interval's entries
    together, then the shared variables."""

    nlp: dict
    derivatives: dict
    terms: ca.Function
    n_constraints: int  # per interval


def interval_index(nx: int, nz: int, N: int, n_shared: int = 0) -> np.ndarray:
    """(2 nx + nz + n_shared, N) positions in x of each interval's w = (s_k, s_k+1, z_k, v)."""
    nS, k = nx * (N + 1), np.arange(N)
    n0 = nS + nz * N
    return np.vstack([nx * k + i for i in range(nx)] + [nx * (k + 1) + i for i in range(nx)]
                     + [nS + nz * k + i for i in range(nz)] + [np.full(N, n0 + i) for i in range(n_shared)])


def build_separable(nx: int, nz: int, groups: list[tuple[IntervalDerivatives, np.ndarray]], Q: np.ndarray,
                    linear: sps.spmatrix | None = None, terminal: tuple[int, float] | None = None,
                    n_shared: int = 0) -> SeparableNLP:
    """Pose sum_k f_k + W (x_j - p)^2 subject to c_k (interval order) and ``linear`` @ x.

    Parameters
    ----------
    nx, nz : states per node, controls per interval.
    groups : (derivatives of a model, the intervals it serves); every interval in exactly one group.
    Q : (nq, N) data of the intervals, column k passed to interval k's model.
    linear : (m, n) constant rows appended to the constraints, or None.
    terminal : (j, W): the term W (x_j - p)^2, p the NLP's scalar parameter; or None.
    n_shared : variables every interval takes (the models derived with the same ``n_shared``), last in x.
    """
    N = Q.shape[1]
    n, nw = nx * (N + 1) + nz * N + n_shared, 2 * nx + nz + n_shared
    nc = groups[0][0].n_constraints
    m_lin = 0 if linear is None else linear.shape[0]
    idx = interval_index(nx, nz, N, n_shared)
    X, P = ca.MX.sym("x", n), ca.MX.sym("p")
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nc * N + m_lin)
    served = np.concatenate([np.asarray(ks, dtype=int) for _, ks in groups])
    if sorted(served.tolist()) != list(range(N)):
        raise ValueError("build_separable: every interval must be in exactly one group")
    f = 0
    term_parts, c_parts, c_rows, g_parts, g_pos = [], [], [], [], []
    j_rows, j_cols, j_parts, h_rows, h_cols, h_parts = [], [], [], [], [], []
    for d, ks in groups:
        ks = np.asarray(ks, dtype=int)
        if len(ks) == 0:
            continue
        if d.n_constraints != nc:
            raise ValueError("build_separable: every interval model must return the same number of constraints")
        M, w_pos = len(ks), idx[:, ks]
        W = ca.reshape(ca.mtimes(_selection(w_pos.T.ravel(), n), X), nw, M)
        q = _dm(Q[:, ks])
        fv, cv = d.values.map(M)(W, q)
        f = f + ca.sum2(fv)
        term_parts.append(fv)
        rows_k = (ks[:, None] * nc + np.arange(nc)[None, :]).ravel()
        c_parts.append(ca.vec(cv))
        c_rows.append(rows_k)
        g_parts.append(ca.vec(d.gradient.map(M)(W, q)))
        g_pos.append(w_pos.T.ravel())
        r, c = (np.asarray(a, dtype=int) for a in d.jacobian_sparsity.get_triplet())
        j_rows.append((ks[:, None] * nc + r[None, :]).ravel())
        j_cols.append(w_pos[c, :].T.ravel())
        j_parts.append(ca.vec(d.jacobian.map(M)(W, q)))
        r, c = (np.asarray(a, dtype=int) for a in d.hessian_sparsity.get_triplet())
        a, b = w_pos[r, :].T.ravel(), w_pos[c, :].T.ravel()
        h_rows.append(np.minimum(a, b))  # upper triangle of the whole matrix
        h_cols.append(np.maximum(a, b))
        lam_k = ca.reshape(ca.mtimes(_selection(rows_k, nc * N + m_lin), lam_g), nc, M)
        h_parts.append(ca.vec(d.hessian.map(M)(W, q, lam_k, lam_f)))
    rows = np.concatenate(c_rows)
    # the transposed selections place each part's entries at their rows (repeated positions summed)
    g = ca.mtimes(_selection(rows, nc * N).T, ca.vertcat(*c_parts))
    terms = ca.Function("terms", [X], [ca.mtimes(ca.horzcat(*term_parts), _selection(served, N))])
    grad = ca.mtimes(_selection(np.concatenate(g_pos), n).T, ca.vertcat(*g_parts))
    j_rows, j_cols, j_vals = np.concatenate(j_rows), np.concatenate(j_cols), ca.vertcat(*j_parts)
    if m_lin:
        A = sps.coo_matrix(linear)
        g = ca.vertcat(g, ca.mtimes(_dm(A), X))
        j_rows, j_cols = np.concatenate([j_rows, nc * N + A.row]), np.concatenate([j_cols, A.col])
        j_vals = ca.vertcat(j_vals, _dm(A.data))
    h_rows, h_cols, h_vals = np.concatenate(h_rows), np.concatenate(h_cols), ca.vertcat(*h_parts)
    if terminal is not None:
        j, weight = terminal
        f = f + weight * (X[j] - P) ** 2
        unit = np.zeros(n)
        unit[j] = 1.0
        grad = grad + _dm(unit) * (2.0 * weight * (X[j] - P))
        h_rows, h_cols = np.append(h_rows, j), np.append(h_cols, j)
        h_vals = ca.vertcat(h_vals, 2.0 * weight * lam_f)
    jac = _summed(nc * N + m_lin, n, j_rows, j_cols, j_vals)
    hess = _summed(n, n, h_rows, h_cols, h_vals)
    derivatives = {
        "grad_f": ca.Function("grad_f", [X, P], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("jac_g", [X, P], [g, jac], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("hess_lag", [X, P, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"],
                                ["triu_hess_gamma_x_x"]),
    }
    return SeparableNLP({"x": X, "p": P, "f": f, "g": g}, derivatives, terms, nc)
