import json

import pytest

from hpfviz.cli import main

KEYS = {"grid", "free_cells", "unreachable_cells", "solver", "iterations", "residual", "solve_s", "flat_cells",
        "min_grad", "bc"}


def test_solve_json_has_the_documented_keys(capsys):
    assert main(["solve", "paper-room", "--json", "--solver", "gmg"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert KEYS <= set(js)
    assert js["grid"] == [200, 200] and js["solver"] == "gmg" and js["bc"] == "neumann"
    assert js["residual"] <= 1e-10 and js["unreachable_cells"] == 0


def test_solve_human_summary_and_bc_override(capsys):
    assert main(["solve", "paper-room", "--bc", "dirichlet", "--solver", "gmg", "--tol", "1e-8"]) == 0
    out = capsys.readouterr().out
    assert "dirichlet" in out and "residual" in out and len(out.splitlines()) <= 8


def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path):
    assert main(["solve", "no-such-preset"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hpfviz: error:") and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.json"
    bad.write_text('{"world": {"width": 4, "height": 4, "resolution": 0.1}, "start": [1, 1], "goal": [3, 3],'
                   ' "obstacles": [{"kind": "rect", "x": 2.5, "y": 2.5, "w": 1, "h": 1}]}')
    assert main(["solve", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "goal" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert main(["solve", "paper-room", "--tol", "-1"]) == 2
    with pytest.raises(SystemExit) as exc:  # argparse's own usage errors exit 2 as well
        main(["solve", "paper-room", "--solver", "magic"])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2
