"""The Graphviz export of a diagram: the ``.dot`` text, and an SVG where Graphviz's ``dot`` is installed."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

__all__ = ["write_graphviz"]


def write_graphviz(diagram, path_dot):
    """Write the diagram's Graphviz text to ``path_dot`` and render an SVG if possible.

    Parameters
    ----------
    diagram : Diagram
    path_dot : str or Path
        The ``.dot`` file to write (parent folders are created).

    Returns
    -------
    Path or None
        The SVG file (``path_dot`` with suffix ``.svg``) if Graphviz's ``dot``
        is on PATH and succeeded; otherwise None, with a message on stdout
        saying why.
    """
    path_dot = Path(path_dot)
    path_dot.parent.mkdir(parents=True, exist_ok=True)
    path_dot.write_text(diagram.GetGraphvizString())
    dot = shutil.which("dot")
    if dot is None:
        print(f"write_graphviz: wrote {path_dot}; Graphviz 'dot' is not on PATH, "
              "so no SVG was rendered (install graphviz to get one).")
        return None
    path_svg = path_dot.with_suffix(".svg")
    result = subprocess.run([dot, "-Tsvg", str(path_dot), "-o", str(path_svg)],
                            capture_output=True, text=True, check=False)
    if result.returncode != 0:
        print(f"write_graphviz: wrote {path_dot}; 'dot' failed ({result.returncode}): "
              f"{result.stderr.strip()}")
        return None
    return path_svg
