"""Where the package's files are: the robot models and the bundled data.

No Drake import here: the learning core uses this module too.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

_HERE = Path(__file__).resolve().parent


def models_dir() -> Path:
    """Return the folder that holds the robot models and their package.xml.

    In a source checkout (or an editable install) this is the repository's
    top-level ``models/``; in an installed wheel it is ``drake_flowfield/models``.

    Raises:
        FileNotFoundError: if neither location holds a ``package.xml``.
    """
    candidates = []
    spec = importlib.util.find_spec("drake_flowfield.models")
    if spec is not None and spec.submodule_search_locations:
        candidates.extend(Path(p) for p in spec.submodule_search_locations)
    candidates += [_HERE / "models", _HERE.parent / "models"]
    for candidate in candidates:
        if (candidate / "package.xml").is_file():
            return candidate
    raise FileNotFoundError(
        "drake_flowfield's models folder (with package.xml) was not found; "
        f"looked in: {', '.join(str(c) for c in candidates)}")


def data_dir() -> Path:
    """Return the folder of the bundled data sets (``drake_flowfield/data``)."""
    return _HERE / "data"


def examples_dir() -> Path:
    """Return the folder of the example scenarios (top-level ``examples/``).

    Installed from a wheel it is ``drake_flowfield/examples``.
    """
    for candidate in (_HERE / "examples", _HERE.parent / "examples"):
        if (candidate / "stop_and_switch.yaml").is_file():
            return candidate
    raise FileNotFoundError("drake_flowfield's examples folder (with stop_and_switch.yaml) "
                            "was not found")
