"""The assembled derivatives of a separable NLP against CasADi's own differentiation of the same problem."""

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sps

from hhv_nlp.ocp.separable import build_separable, interval_derivatives, interval_index

NX, NZ, NQ, N = 2, 2, 2, 7


def _model(kind: int, nv: int = 0) -> ca.Function:
    """An interval model; with ``nv`` shared variables v, which enter its objective and constraints."""
    s0, s1, z, q = ca.SX.sym("s0", NX), ca.SX.sym("s1", NX), ca.SX.sym("z", NZ), ca.SX.sym("q", NQ)
    v = ca.SX.sym("v", nv)
    a = ca.sum1(v) if nv else 0.0
    b = v[0] * v[-1] if nv else 0.0
    rhs = ca.vertcat(z[0] * ca.sin(s0[1] + a) - q[0] * s0[0] ** 2, z[1] * s1[0] + ca.exp(0.3 * s0[1] * z[0] * (1 + b)))
    f = (z[0] ** 2 + q[1] * z[1] ** 4 + s1[1] * z[1]) if kind == 0 else ca.cosh(z[0] - z[1]) * (1 + s0[0] ** 2)
    c = ca.vertcat(s1 - s0 - 0.5 * rhs, z[0] * z[1] - s1[1] ** 3)
    return ca.Function(f"m{kind}", [s0, s1, z, q] + ([v] if nv else []), [f + b * z[0] ** 2, c])


@pytest.mark.parametrize("nv", [0, 2])  # without and with variables shared by every interval
def test_assembled_derivatives_equal_casadi_differentiation_of_the_whole_problem(nv):
    rng = np.random.default_rng(3)
    Q = rng.uniform(0.5, 1.5, (NQ, N))
    models = [_model(0, nv), _model(1, nv)]
    ks = [np.array([0, 2, 3, 6]), np.array([1, 4, 5])]
    n = NX * (N + 1) + NZ * N + nv
    A = sps.random(3, n, density=0.3, random_state=1, format="csr")
    j, weight = NX * N, 7.0
    groups = [(interval_derivatives(m, NX, NZ, NQ, nv), k) for m, k in zip(models, ks, strict=True)]
    sep = build_separable(NX, NZ, groups, Q, linear=A, terminal=(j, weight), n_shared=nv)
    # the same problem as one SX graph, differentiated by CasADi
    x, p = ca.SX.sym("x", n), ca.SX.sym("p")
    idx = interval_index(NX, NZ, N, nv)
    f, cs = weight * (x[j] - p) ** 2, [None] * N
    for m, k_group in zip(models, ks, strict=True):
        for k in k_group:
            w = x[idx[:, k].tolist()]
            parts = [w[:NX], w[NX:2 * NX], w[2 * NX:2 * NX + NZ], Q[:, k]] + ([w[2 * NX + NZ:]] if nv else [])
            fk, ck = m(*parts)
            f, cs[k] = f + fk, ck
    g = ca.vertcat(*cs, ca.mtimes(ca.DM(A), x))
    lam_f, lam_g = ca.SX.sym("lf"), ca.SX.sym("lg", g.numel())
    ref = ca.Function("ref", [x, p, lam_f, lam_g],
                      [f, ca.gradient(f, x), g, ca.jacobian(g, x),
                       ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])])
    xv, pv = rng.normal(size=n), 0.4
    lf, lg = 1.3, rng.normal(size=g.numel())
    f_ref, grad_ref, g_ref, J_ref, H_ref = (np.asarray(ca.DM(v).full()) for v in ref(xv, pv, lf, lg))
    d = sep.derivatives
    f_a, grad_a = (np.asarray(v.full()) for v in d["grad_f"](xv, pv))
    g_a, J_a = (np.asarray(ca.DM(v).full()) for v in d["jac_g"](xv, pv))
    H_a = np.asarray(ca.DM(d["hess_lag"](xv, pv, lf, lg)).full())
    np.testing.assert_allclose(f_a, f_ref, rtol=1e-12)
    np.testing.assert_allclose(grad_a, grad_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g_a, g_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(J_a, J_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(H_a, H_ref, rtol=1e-12, atol=1e-12)
    # the per-interval objective terms add up to the objective without its terminal term
    terms = np.asarray(sep.terms(xv)).ravel()
    assert terms.shape == (N,)
    assert abs(terms.sum() + weight * (xv[j] - pv) ** 2 - f_a.item()) < 1e-10
    # and IPOPT solves with them (a feasible problem: bounds make it well posed)
    solver = ca.nlpsol("s", "ipopt", sep.nlp, {**sep.derivatives, "ipopt.print_level": 0, "print_time": False,
                                                "ipopt.sb": "yes"})
    res = solver(x0=np.zeros(n), lbx=-2, ubx=2, lbg=np.r_[np.zeros(3 * N), -np.inf * np.ones(3)],
                 ubg=np.r_[np.zeros(3 * N), np.inf * np.ones(3)], p=pv)
    ref_solver = ca.nlpsol("r", "ipopt", {"x": x, "p": p, "f": f, "g": g},
                           {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
    res_ref = ref_solver(x0=np.zeros(n), lbx=-2, ubx=2, lbg=np.r_[np.zeros(3 * N), -np.inf * np.ones(3)],
                         ubg=np.r_[np.zeros(3 * N), np.inf * np.ones(3)], p=pv)
    assert solver.stats()["success"] and ref_solver.stats()["success"]
    assert abs(float(res["f"]) - float(res_ref["f"])) < 1e-7
