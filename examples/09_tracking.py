"""09 - Tracking a moving centre line (paper Fig. 20).

Teaches: the road field can move: y_ref(t) is a unit square pulse or a sine, and the jointly
sensitive planner (16) follows it.  Prints the RMS tracking error over the second half.

Run: python examples/09_tracking.py [--quick] [--out DIR]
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
ap.add_argument("--out", help="directory for the figures (default: a temporary directory)")
args = ap.parse_args()
quick = args.quick or os.environ.get("HPFVIZ_QUICK") == "1"
out = Path(args.out or tempfile.mkdtemp(prefix="hpfviz-ex-"))
out.mkdir(parents=True, exist_ok=True)

from hpfviz.field.analytic import field_for  # noqa: E402

pulse = hpfviz.load_scenario("paper-tracking")
data = pulse.model_dump()
data["field"]["analytic"]["y_ref"].update(kind="sine", t0=10.0, period=20.0)
sine = hpfviz.Scenario.model_validate(data)
T = 20.0 if quick else 60.0
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
for ax, (label, sc) in zip(axes, (("square pulse", pulse), ("sine", sine))):
    run = hpfviz.simulate(sc, "dd-joint", duration=T)
    ref = field_for(sc)
    ax.plot(run.t, [ref.centre(t) for t in run.t], "k--", label="y_ref(t)")
    ax.plot(run.t, run.states[:, 1], label="robot (16)")
    ax.set(title=label, xlabel="t [s]", ylabel="y [m]")
    ax.legend()
    print(f"{label:>12}: RMS error (second half) {run.metrics['road_rms_error_late_m']:.3f} m")
fig.savefig(out / "09_tracking.png")
print(f"wrote {out / '09_tracking.png'}")
