"""The robot layer stays in small modules of small classes (the "one job per system" rule)."""

from __future__ import annotations

import ast
from pathlib import Path

import drake_flowfield

ROBOT = Path(drake_flowfield.__file__).parent / "robot"
MAX_MODULE_LINES, MAX_CLASS_LINES = 500, 300


def test_no_robot_module_over_500_lines_and_no_class_over_300():
    too_long = []
    for path in sorted(ROBOT.rglob("*.py")):
        text = path.read_text()
        if text.count("\n") > MAX_MODULE_LINES:
            too_long.append(f"{path.name}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_CLASS_LINES:
                    too_long.append(f"{path.name}: class {node.name} {n} lines")
    assert len(list(ROBOT.rglob("*.py"))) > 20            # (the layer is where it is)
    assert not too_long, too_long
