"""03 - Inertia breaks the guarantee (paper eq. 3, Fig. 4).

Teaches: give the point a mass of 1 kg, drive it with the guidance as a force plus a light
linear damping B = 0.2 (x'' = -K grad V - B x'), and it swings wide and hits a wall although it
starts at rest - a collision is a run *status*, not an exception.

Run: python examples/03_inertia_breaks_guarantees.py [--quick] [--out DIR]
"""

import argparse
import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import hpfviz  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", help="small and fast (also HPFVIZ_QUICK=1)")
ap.add_argument("--out", help="directory for the figure (default: a temporary directory)")
args = ap.parse_args()
quick = args.quick or os.environ.get("HPFVIZ_QUICK") == "1"
out = Path(args.out or tempfile.mkdtemp(prefix="hpfviz-03-"))
out.mkdir(parents=True, exist_ok=True)

sc = hpfviz.load_scenario("paper-room")
field = hpfviz.solve_field(sc)
run = hpfviz.simulate(sc, "linear-damping", {"K": 4.0, "B": 0.2}, field=field, duration=20.0 if quick else 60.0)
m = run.metrics
print(f"linear damping B = 0.2: {run.status} at t = {m['collision_time_s']} s, min clearance {m['min_clearance_m']:.4f} m")

path = field.trace()
fig, ax = plt.subplots(figsize=(5.5, 5.5), constrained_layout=True)
ax.imshow(sc.occupancy(), origin="lower", extent=(0, 10, 0, 10), cmap="Greys", alpha=0.7)
ax.plot(path[:, 0], path[:, 1], "k--", label="kinematic path")
ax.plot(run.positions[:, 0], run.positions[:, 1], "r-", label=f"mass 1 kg, B = 0.2 ({run.status})")
ax.plot(*run.positions[-1], "rX", ms=12)
ax.legend(loc="lower right")
fig.savefig(out / "03_inertia.png")
print(f"wrote {out / '03_inertia.png'}")
