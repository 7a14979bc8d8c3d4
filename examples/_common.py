"""The examples' shared command line: ``--quick`` (or ``HPFVIZ_QUICK=1``) and ``--out DIR``.

Not an example itself (no number): ``python examples/NN_*.py`` finds it beside the script.
"""

import argparse
import os
import tempfile
from pathlib import Path


def example_args(doc: str, quick_help: str = "small and fast") -> tuple[bool, Path]:
    """Parse the example's flags; returns ``(quick, out)`` with ``out`` an existing directory
    (default: a fresh temporary one) for the figures the example writes."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"{quick_help} (also HPFVIZ_QUICK=1)")
    ap.add_argument("--out", help="directory for the figures (default: a temporary directory)")
    args = ap.parse_args()
    quick = args.quick or os.environ.get("HPFVIZ_QUICK") == "1"
    out = Path(args.out or tempfile.mkdtemp(prefix="hpfviz-ex-"))
    out.mkdir(parents=True, exist_ok=True)
    return quick, out
