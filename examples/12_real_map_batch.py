"""12 - Bring your own map: import a real map and run a batch study.

Teaches: read a MovingAI benchmark map and its .scen (y runs downwards there; hpfviz converts
to y up), build a scenario from one .scen line, and run a batch study of several lines: success
and collision rates and the ratio of the HPF path length to the grid-optimal length.  Uses the
real maps in ../shared/maps when present, else a small generated map.  (Slot 11 is the live
viser lab example.)

Teaches also: a batch over several processes needs the script's ``if __name__ == "__main__":`` guard.

Run: python examples/12_real_map_batch.py [--quick] [--out DIR]
"""

from pathlib import Path

from _common import example_args  # --quick / --out, shared by the examples
from hpfviz.batch import plan, run_batch, success_map
from hpfviz.scenario.maps import load_map, scenario_from_scen


def main():
    quick, out = example_args(__doc__)

    shared = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
    if (shared / "random-32-32-20.map").is_file():
        map_path, scen_path = shared / "random-32-32-20.map", shared / "random-32-32-20-random-1.scen"
    else:  # a 16 x 16 map with a few walls and its own .scen
        rows = ["." * 16] * 16
        rows[5], rows[10] = "@" * 11 + "." * 5, "." * 5 + "@" * 11
        map_path, scen_path = out / "walls.map", out / "walls.scen"
        map_path.write_text("type octile\nheight 16\nwidth 16\nmap\n" + "\n".join(rows) + "\n")
        scen_path.write_text("version 1\n0\twalls.map\t16\t16\t1\t1\t14\t14\t30.0\n0\twalls.map\t16\t16\t2\t14\t13\t1\t25.0\n")

    occ = load_map(map_path)
    print(occ.summary())
    # grid cells of 1/3 m: an odd subdivision keeps the .scen cell centres at grid-cell centres
    sc = scenario_from_scen(map_path, scen_path, 0, resolution=1 / 3, field={"inflate": 0.2})
    p = plan(sc, ["kinematic", "nadf"], {"K": 5.0}, scen=str(scen_path), limit=3 if quick else 40,
             duration=60.0 if quick else 300.0)
    study = run_batch(p, workers=1 if quick else None, progress=not quick)
    for s in study.summary.values():
        print(s.line())
    success_map(study, sc, out / "12_success_map.png")
    print(f"wrote {out / '12_success_map.png'}")


if __name__ == "__main__":  # needed: the batch's worker processes re-import this script
    main()
