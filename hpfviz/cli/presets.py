"""``hpfviz presets``: list the built-in scenarios, one line each."""

from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("presets", help="list the built-in scenario presets", description=__doc__)
    p.add_argument("--json", action="store_true", help="print {name: description} as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..scenario import preset_summaries

    summaries = preset_summaries()
    if args.json:
        print(json.dumps(summaries, indent=2))
    else:
        width = max(map(len, summaries), default=0)
        for name, text in summaries.items():
            print(f"{name:<{width}}  {text}")
    return 0
