"""The parameters' contract with their users' params files: every parameter's name, type,
default, unit, bounds and choices (not its wording). ``tests/fixtures/parameters.json`` holds
the contract as it was agreed; ``tests/test_config.py`` holds the code to it. A deliberate
change (a new parameter, a default or bound changed on purpose) is written there with::

    .venv/bin/python -m tests.tools.parameters_contract > tests/fixtures/parameters.json
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

FILE = Path(__file__).resolve().parents[1] / "fixtures" / "parameters.json"


def contract() -> dict[str, dict[str, Any]]:
    """The contract of the code as it is now."""
    from xy_interfaces_py.config import GRAPH_PARAMETERS, PARAMETERS

    return {spec.name: {"type": spec.kind.__name__,
                        "default": list(spec.default) if isinstance(spec.default, tuple)
                        else spec.default,
                        "unit": spec.unit, "minimum": spec.minimum, "maximum": spec.maximum,
                        "exclusive_minimum": spec.exclusive_minimum,
                        "choices": None if spec.choices is None else list(spec.choices)}
            for spec in [*PARAMETERS, *GRAPH_PARAMETERS]}


def agreed() -> dict[str, dict[str, Any]]:
    """The contract as agreed (the fixture file)."""
    return json.loads(FILE.read_text())  # type: ignore[no-any-return]


if __name__ == "__main__":
    print(json.dumps(contract(), indent=1))
