import numpy as np

from hpfviz.field import solve_field
from hpfviz.scenario import load_scenario


def test_paper_room_solves_and_traces_to_goal():
    sc = load_scenario("paper-room")
    f = solve_field(sc)
    assert f.info.method == "gmg"  # the default solver
    assert f.potential.shape == (200, 200) and f.descent.shape == (200, 200, 2)
    assert np.isnan(f.potential[~f.free]).all() and np.isfinite(f.potential[f.free]).all()
    path = f.trace()
    assert np.linalg.norm(path[-1] - np.array(sc.goal)) <= f.goal_radius()
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert 19.5 < length < 20.7  # docs/reference-room.md: kinematic path 20.0 m
    js = f.to_json()
    for k in ("grid", "free_cells", "unreachable_cells", "solver", "iterations", "residual", "solve_s",
              "flat_cells", "min_grad", "bc"):
        assert k in js


def test_warm_up_touches_every_level_kind():
    """The lab's start-up warm-up solve must load every compiled kernel a real solve uses."""
    from hpfviz.field import gmg as G
    from hpfviz.field import engine
    from hpfviz.field.engine import _warm_up_layout, warm_up
    from hpfviz.field.problem import build_problem

    blocked, grid, start, goal = _warm_up_layout()
    prob, _, _ = build_problem(blocked, grid, start, goal)
    gm = G.GMG(G.Level(*prob.stencil()[:4]))
    assert gm.fine is not None and gm.packed_levels and gm.lu is not None
    warm_up()
    assert engine._WARM["done"]  # the warm-up solve ran (once per process; its time is no test matter)
