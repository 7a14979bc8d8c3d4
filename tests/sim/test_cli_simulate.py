"""``hpfviz simulate`` and ``hpfviz compare``: JSON keys, tables, parameter routing, exit 2 on mistakes."""

import csv
import io
import json

import pytest

from hpfviz.cli import main
from hpfviz.cli.simulate import apply_params, parse_controller_specs
from hpfviz.errors import UserError
from hpfviz.sim import METRIC_NAMES

FAST = ["--duration", "3", "--dt", "0.05"]


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_simulate_json_document(capsys):
    rc, out, _ = run(capsys, "simulate", "apf-trap", "--controller", "nadf", "--controller", "apf",
                     "--param", "nadf.Bd=4", "--param", "apf.eta=0.1", "--json", *FAST)
    assert rc == 0
    doc = json.loads(out)
    assert set(doc) == {"scenario", "field", "runs"}
    assert doc["scenario"] == "apf-trap" and doc["field"]["grid"] == [200, 200]
    assert [r["controller"] for r in doc["runs"]] == ["nadf", "apf"]
    nadf, apf = doc["runs"]
    assert nadf["params"]["Bd"] == 4 and apf["params"]["eta"] == 0.1
    for r in doc["runs"]:
        assert {"controller", "params", "status", "metrics", "events"} <= set(r)
        assert r["status"] in ("reached", "collided", "timeout")
        assert set(METRIC_NAMES) <= set(r["metrics"])
        assert "t" not in r  # series only with --series


def test_simulate_one_controller_takes_bare_params_and_series(capsys):
    rc, out, _ = run(capsys, "simulate", "paper-room", "--controller", "linear-damping", "--param", "B=0.2",
                     "--json", "--series", *FAST)
    r = json.loads(out)["runs"][0]
    assert rc == 0 and r["params"]["B"] == 0.2 and len(r["t"]) == len(r["states"]) == 61


def test_simulate_summary_text(capsys):
    rc, out, _ = run(capsys, "simulate", "paper-room", *FAST)
    assert rc == 0 and out.startswith("nadf") and "settling_time_s" in out and "min_clearance_m" in out


def test_compare_table_and_csv(capsys):
    rc, out, _ = run(capsys, "compare", "paper-room", "--controllers",
                     "nadf,linear-damping:B=0.2,linear-damping:B=2", *FAST)
    lines = out.strip().splitlines()
    assert rc == 0 and len(lines) == 5 and "settling_time_s" in lines[0]
    assert "linear-damping B=0.2" in out and "linear-damping B=2" in out
    rc, out, _ = run(capsys, "compare", "paper-room", "--controllers", "nadf,kinematic", "--csv", *FAST)
    rows = list(csv.DictReader(io.StringIO(out)))
    assert rc == 0 and [r["controller"] for r in rows] == ["nadf", "kinematic"]
    assert float(rows[0]["path_length_m"]) > 0 and set(METRIC_NAMES) <= set(rows[0])


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "paper-room", "--controller", "bogus"], "accepted: "),
    (["simulate", "paper-room", "--controller", "nadf", "--param", "Bd=-1"], "0 < Bd <= 10000"),
    (["simulate", "paper-room", "--controller", "nadf", "--param", "Q=1"], "unknown parameter 'Q'"),
    (["simulate", "paper-room", "--controller", "nadf", "--controller", "kinematic", "--param", "K=1"],
     "name the one it applies to"),
    (["simulate", "paper-room", "--controller", "nadf", "--param", "apf.eta=1"], "not among the runs"),
    (["simulate", "paper-room", "--duration", "1e9"], "MAX_DURATION_S"),
    (["simulate", "paper-room", "--param", "noequals"], "KEY=VALUE"),
    (["compare", "paper-room", "--controllers", "nadf,dd-joint"], "diff-drive robot"),
    (["simulate", "no-such-preset"], "presets:"),
])
def test_user_errors_exit_2_with_one_line(capsys, argv, needle):
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and out == ""
    assert err.startswith("hpfviz: error: ") and needle in err and err.count("\n") == 1


def test_spec_parsing():
    assert parse_controller_specs(["a,b:X=1,Y=true", "c"]) == [("a", {}), ("b", {"X": 1, "Y": True}), ("c", {})]
    with pytest.raises(UserError):
        parse_controller_specs(["X=1"])
    runs = apply_params(parse_controller_specs(["nadf", "nadf:Bd=1"]), ["nadf.K=3"])
    assert runs == [("nadf", {"K": 3}), ("nadf", {"Bd": 1, "K": 3})]
