"""The random-start safety study: each cell is the batch study it names; the CLI writes the figure."""

from __future__ import annotations

import json

import pytest

from hpfviz.batch import plan, run_batch
from hpfviz.cli import main
from hpfviz.planners.safety import safety_figure, safety_study
from hpfviz.scenario import load_scenario


def test_cells_are_batch_studies(tmp_path):
    sc = load_scenario("paper-room")
    st = safety_study(sc, ["kinematic", "nadf"], inflates=(0.0, 0.2), gains=(2.0,), starts=12, progress=False)
    assert [(c.controller, c.inflate, c.K) for c in st.cells] == [
        ("kinematic", 0.0, 2.0), ("nadf", 0.0, 2.0), ("kinematic", 0.2, 2.0), ("nadf", 0.2, 2.0)]
    for c in st.cells:
        assert c.runs == 12 and c.reach + c.collide + c.timeout == pytest.approx(1.0)
    # the inflated cell equals a batch study run on its own (same starts, seed, gain, Bd)
    data = sc.model_dump()
    data["field"]["inflate"] = 0.2
    ref = run_batch(plan(type(sc).model_validate(data), ["nadf"], {"K": 2.0, "Bd": 2.5}, starts=12), workers=1,
                    progress=False).summary["nadf"]
    cell = st.cells[3]
    assert (cell.reach, cell.collide, cell.timeout) == (ref.success_rate, ref.collision_rate, ref.timeout_rate)
    out = safety_figure(st, tmp_path / "safety.png")
    assert out.stat().st_size > 20000


def test_cli_safety_json(capsys, tmp_path):
    code = main(["arena", "paper-room", "--study", "safety", "--starts", "6", "--controllers", "nadf", "--json",
                 "--no-progress", "--out", str(tmp_path)])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["controllers"] == ["nadf"] and len(data["cells"]) == 12 and data["starts"] == 6
    assert (tmp_path / "safety.png").is_file()


def test_cli_safety_needs_a_scenario_goal(capsys, tmp_path):
    from pathlib import Path

    data = Path(__file__).resolve().parents[1] / "data"
    code = main(["arena", str(data / "arena-40x30.map"), "--study", "safety", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "--study safety runs random starts" in err and len(err.strip().splitlines()) == 1
