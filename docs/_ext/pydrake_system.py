"""A Sphinx directive for Drake's ``.. pydrake_system::`` blocks (Drake's own is not in the
pip wheel): a block diagram of the System's input and output ports, as a table.

The block holds YAML, as in Drake's C++ ``@system`` blocks::

    .. pydrake_system::

        name: FlowFieldCommand
        input_ports:
        - p_WT
        output_ports:
        - p_WT_desired

An entry may carry a note in parentheses (``- K_trans (variable_gains=True)``): the
port exists only under that condition; the note is shown beside the port's name.
"""

import re

import yaml
from docutils import nodes
from sphinx.util.docutils import SphinxDirective

_PORT = re.compile(r"^\s*(?P<name>[^\s(]+)\s*(?:\((?P<note>.*)\))?\s*$")


def parse_block(text: str) -> dict:
    """``{"name": str, "input_ports": [(name, note)], "output_ports": [(name, note)]}``.

    Raises ValueError for a block that is not a mapping with a name.
    """
    data = yaml.safe_load(text) or {}
    if not isinstance(data, dict) or not data.get("name"):
        raise ValueError("a pydrake_system block needs a mapping with a 'name'")
    out = {"name": str(data["name"])}
    for key in ("input_ports", "output_ports"):
        ports = []
        for entry in data.get(key) or []:
            m = _PORT.match(str(entry))
            if m is None:
                raise ValueError(f"{key}: cannot read the port {entry!r}")
            ports.append((m.group("name"), m.group("note") or ""))
        out[key] = ports
    return out


def _port_cell(port):
    para = nodes.paragraph()
    if port is None:
        return nodes.entry("", para)
    name, note = port
    para += nodes.literal(text=name)
    if note:
        para += nodes.Text(f" ({note})")
    return nodes.entry("", para)


class PydrakeSystem(SphinxDirective):
    """``.. pydrake_system::`` with a YAML body: the System drawn as inputs -> name -> outputs."""

    has_content = True

    def run(self):
        try:
            block = parse_block("\n".join(self.content))
        except (ValueError, yaml.YAMLError) as err:
            raise self.error(f"pydrake_system: {err}") from None
        ins, outs = block["input_ports"], block["output_ports"]
        rows = max(len(ins), len(outs), 1)
        table = nodes.table(classes=["pydrake-system"])
        group = nodes.tgroup(cols=3)
        table += group
        for width in (40, 20, 40):
            group += nodes.colspec(colwidth=width)
        head = nodes.thead()
        group += head
        row = nodes.row()
        for title in ("input ports", "system", "output ports"):
            row += nodes.entry("", nodes.paragraph(text=title))
        head += row
        body = nodes.tbody()
        group += body
        for i in range(rows):
            row = nodes.row()
            row += _port_cell(("→ " + ins[i][0], ins[i][1]) if i < len(ins) else None)
            if i == 0:
                name = nodes.entry("", nodes.paragraph("", "", nodes.strong(text=block["name"])),
                                   morerows=rows - 1)
                row += name
            row += _port_cell((outs[i][0] + " →", outs[i][1]) if i < len(outs) else None)
            body += row
        noted = any(note for _, note in ins + outs)
        caption = nodes.paragraph(text=f"{block['name']}: {len(ins)} input and {len(outs)} "
                                       "output ports" + ("; a note in parentheses: the port "
                                                         "exists only so." if noted else "."))
        return [table, caption]


def setup(app):
    app.add_directive("pydrake_system", PydrakeSystem)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
