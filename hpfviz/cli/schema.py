"""``hpfviz schema``: print the JSON Schema of the scenario format (from the pydantic model)."""

from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("schema", help="print the JSON Schema of the scenario format", description=__doc__)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..scenario import Scenario

    print(json.dumps(Scenario.model_json_schema(), indent=2))
    return 0
