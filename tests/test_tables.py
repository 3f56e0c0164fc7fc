"""Smooth tables: one spline, evaluated by CasADi (symbolic) and SciPy (numeric)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from hhv_nlp.models.tables import SmoothTable


def _cubic(x, y):
    return 0.3 * x**3 - 1.2 * x**2 * y + 0.5 * y**3 + 2.0 * x * y - y + 4.0


def test_a_cubic_is_reproduced_exactly_by_both_evaluators():
    """The not-a-knot cubic spline reproduces any polynomial of degree 3 in each input: an independent answer."""
    gx = np.array([0.0, 0.4, 1.1, 1.5, 2.3, 3.0])
    gy = np.array([-1.0, -0.2, 0.5, 0.9, 2.0])
    table = SmoothTable("cubic", [gx, gy], _cubic(*np.meshgrid(gx, gy, indexing="ij")))
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0.0, 3.0, 500), rng.uniform(-1.0, 2.0, 500)
    np.testing.assert_allclose(table(x, y), _cubic(x, y), rtol=0, atol=1e-11)
    sx, sy = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("f", [sx, sy], [table(sx, sy)])
    np.testing.assert_allclose(np.asarray(f.map(500)(x, y)).ravel(), _cubic(x, y), rtol=0, atol=1e-11)


def test_one_input_table_interpolates_and_clamps():
    g = np.linspace(1.0, 4.0, 9)
    v = np.log(g) + np.sin(3 * g)
    table = SmoothTable("one", [g], v)
    np.testing.assert_allclose(table(g), v, rtol=0, atol=1e-12)
    assert table(0.2) == table(1.0) and table(9.0) == table(4.0)  # clamped to the grid, not extrapolated
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [table(x)])
    pts = np.linspace(0.5, 4.5, 101)
    np.testing.assert_allclose(np.asarray(f.map(101)(pts)).ravel(), table(pts), rtol=0, atol=1e-12)


def test_numeric_keeps_the_shape_of_its_inputs():
    g = np.linspace(0.0, 1.0, 6)
    table = SmoothTable("shape", [g, g], np.add.outer(g, g**2))
    a = np.full((3, 4), 0.25)
    assert table(a, 0.5).shape == (3, 4)
    assert isinstance(table(0.1, 0.2), float)
    np.testing.assert_allclose(table(a, 0.5), 0.25 + 0.25, atol=1e-12)
