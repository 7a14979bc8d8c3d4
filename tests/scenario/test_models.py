import json
import math

import numpy as np
import pytest
from pydantic import ValidationError

from hpfviz.errors import UserError, format_validation_error
from hpfviz.scenario import Scenario, load_scenario, parse_scenario, preset_names

EXAMPLE = """{
  "name": "room",
  "world": {"width": 10.0, "height": 10.0, "resolution": 0.05},
  "obstacles": [
    {"kind": "rect", "x": 3.2, "y": 0.0, "w": 0.2, "h": 6.8},
    {"kind": "circle", "x": 5.0, "y": 5.0, "r": 0.5},
    {"kind": "polygon", "points": [[1, 1], [2, 1], [1.5, 2]]}
  ],
  "start": [1.6, 1.5],
  "goal": [8.6, 8.6],
  "field": {"bc": "neumann"},
  "robot": {"kind": "point", "mass": 1.0}
}"""


def base(**over):
    d = json.loads(EXAMPLE)
    d.update(over)
    return d


def test_issue_example_is_accepted_as_written():
    sc = parse_scenario(EXAMPLE)
    assert sc.grid().shape == (200, 200)
    assert [o.kind for o in sc.obstacles] == ["rect", "circle", "polygon"]
    # round trip through the same model
    assert Scenario.model_validate_json(sc.model_dump_json()) == sc


def test_rasterisation_rule_cell_centres():
    sc = parse_scenario(EXAMPLE)
    occ = sc.occupancy()
    # the 0.2 m wall x in [3.2, 3.4] covers exactly the 4 cell centres 3.225..3.375
    row = occ[10]
    assert np.flatnonzero(row[60:72]).tolist() == [4, 5, 6, 7]
    # the circle of radius 0.5 covers about pi r^2 / h^2 cells
    disk = occ[85:115, 85:115].sum()
    assert abs(disk - math.pi * 0.25 / 0.05**2) / disk < 0.05


def test_thin_obstacle_never_vanishes():
    sc = Scenario.model_validate(base(obstacles=[{"kind": "rect", "x": 5.01, "y": 0.0, "w": 0.01, "h": 3.0}]))
    assert sc.occupancy().sum() >= 1


@pytest.mark.parametrize(
    "over, needle",
    [
        ({"start": [-1.0, 1.0]}, "start"),
        ({"goal": [11.0, 5.0]}, "goal"),
        ({"world": {"width": -1, "height": 10, "resolution": 0.05}}, "world.width"),
        ({"world": {"width": 10, "height": 10, "resolution": 0.001}}, "exceeds the cap"),
        ({"obstacles": [{"kind": "circle", "x": 1, "y": 1, "r": 0}]}, "obstacles.0.circle.r"),
        ({"robot": {"kind": "tank"}}, "robot"),
        ({"extra_field": 1}, "extra_field"),
    ],
)
def test_invalid_input_names_the_field(over, needle):
    with pytest.raises(UserError) as ei:
        parse_scenario(json.dumps(base(**over)))
    assert needle in str(ei.value)


def test_example_layout_problem_is_reported_not_hidden():
    # the issue's example parses, but its start lies inside its own triangle: the layout
    # check (run by every solve and simulation) names the field
    sc = parse_scenario(EXAMPLE)
    with pytest.raises(ValidationError) as ei:
        sc.check_layout()
    assert "start" in format_validation_error(ei.value) and "obstacles[2]" in str(ei.value)


@pytest.mark.parametrize(
    "over, needle",
    [
        ({"goal": [5.0, 5.0]}, "goal: [5.0, 5.0] lies inside obstacles[1]"),
        ({"obstacles": [{"kind": "rect", "x": 3.2, "y": 0.0, "w": 0.2, "h": 10.0}]}, "goal: is unreachable"),
        ({"field": {"inflate": 1.0}, "obstacles": [{"kind": "circle", "x": 1, "y": 1, "r": 0.3}]}, "start"),
    ],
)
def test_layout_errors_name_the_field(over, needle):
    d = base(**over)
    d["start"] = [1.0, 2.5] if "inflate" not in str(over) else [1.0, 1.5]
    sc = Scenario.model_validate(d)
    with pytest.raises(ValidationError) as ei:
        sc.check_layout()
    assert needle in format_validation_error(ei.value)


def test_good_layout_passes_check():
    d = base()
    d["start"] = [1.0, 2.5]
    Scenario.model_validate(d).check_layout()


def test_nan_and_inf_rejected():
    text = EXAMPLE.replace('"start": [1.6, 1.5]', '"start": [NaN, 1.5]')
    with pytest.raises(UserError, match="start"):
        parse_scenario(text)
    d = base()
    d["world"]["width"] = float("inf")
    with pytest.raises(UserError, match="world.width"):
        parse_scenario(json.dumps(d))


@pytest.mark.parametrize("obstacle, needle", [
    ({"kind": "circle", "x": 1.0, "y": 3.0, "r": 1e308}, "obstacles.0.circle.r"),
    ({"kind": "circle", "x": -1e308, "y": 3.0, "r": 0.2}, "obstacles.0.circle.x"),
    ({"kind": "rect", "x": 1.0, "y": 1.0, "w": 2e4, "h": 1.0}, "obstacles.0.rect.w"),
    ({"kind": "polygon", "points": [[0, 0], [1e308, 0], [0, 1e308]]}, "obstacles.0.polygon.points"),
])
def test_obstacle_coordinates_are_capped(obstacle, needle):
    """Found by fuzzing the API: a 1e308 coordinate overflowed the rasteriser (a 500); now a
    422-style message naming the field and the limit (the largest world size)."""
    with pytest.raises(UserError) as ei:
        parse_scenario(json.dumps(base(obstacles=[obstacle])))
    assert needle in str(ei.value) and "10000" in str(ei.value)


def test_rasteriser_survives_huge_shapes():
    from hpfviz.field.geometry import Circle, Rect
    from hpfviz.field.grid import Grid, rasterize

    g = Grid(nx=10, ny=8, resolution=0.1)
    occ = rasterize([Rect(-1e308, 0.25, 1.7e308, 0.1), Circle(1e308, 1e308, 1.0)], g)  # x / h overflows
    assert occ[2].all() and occ.sum() == 10  # the band across the world; the far disk misses


def test_obstacle_cap(monkeypatch):
    from hpfviz import limits

    d = base(obstacles=[{"kind": "circle", "x": 9.5, "y": 0.5, "r": 0.1}] * (limits.MAX_OBSTACLES + 1))
    with pytest.raises(UserError, match="obstacles"):
        parse_scenario(json.dumps(d))


def test_presets_load():
    names = preset_names()
    assert "paper-room" in names and "empty" in names
    for n in names:
        assert load_scenario(n).name == n


def test_unknown_preset_is_a_user_error():
    with pytest.raises(UserError, match="no scenario file or preset"):
        load_scenario("no-such-thing")
