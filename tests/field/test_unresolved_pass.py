"""The flatness test of the deferred remedy in one compiled pass: :func:`unresolved_cells` equals
``region & ~resolved_cells(...) & ~fixed`` cell for cell."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st


@given(st.integers(0, 2**32 - 1), st.integers(1, 30), st.integers(1, 30))
@settings(max_examples=200, deadline=None)
@example(0, 1, 1)
def test_unresolved_cells_are_the_region_off_the_resolved_and_fixed_cells(seed, ny, nx):
    from hpfviz.field import flatness as FL
    from hpfviz.field.problem import interior_faces

    rng = np.random.default_rng(seed)
    region = rng.random((ny, nx)) < 0.8
    fx, fy = interior_faces(rng.random((ny, nx)) < 0.9)
    cx, cy = fx * rng.uniform(0.5, 2.0, fx.shape), fy * rng.uniform(0.5, 2.0, fy.shape)
    scale = 10.0 ** rng.uniform(-40, 0)
    W = scale * (0.3 + FL.THETA * rng.standard_normal((ny, nx)))  # differences near the threshold
    W[rng.random((ny, nx)) < 0.2] = 0.3 * scale  # ties: exactly flat faces
    W[~region] = np.nan
    fixed = rng.random((ny, nx)) < 0.1
    wall_c, wall_value = (0.0, 1.0) if seed % 3 else (1.0, 0.3 * scale * (1 + FL.THETA))
    want = region & ~FL.resolved_cells(W, region, cx, cy, wall_c, wall_value, scale) & ~fixed
    got = FL.unresolved_cells(W, region, cx, cy, wall_c, wall_value, scale, fixed)
    assert got.dtype == np.bool_
    np.testing.assert_array_equal(got, want)
