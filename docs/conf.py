"""Sphinx configuration of the drake_flowfield docs (``sphinx-build -W -b html docs docs/_build/html``).

Installed with ``pip install -e '.[docs]'``. The scenario reference, the CLI reference and
the API pages are generated at build time (``_ext/ff_reference.py``) into ``generated/``.
"""

import os
import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import drake_flowfield  # noqa: E402

project = "drake_flowfield"
author = "drake_flowfield developers"
release = version = drake_flowfield.__version__
copyright = "2026, drake_flowfield developers"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "pydrake_system",
    "ff_reference",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5"]
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"drake_flowfield {release}"

# scikit-learn generates set_fit_request on every estimator: not ours to document.
autodoc_default_options = {"members": True, "show-inheritance": False,
                           "exclude-members": "set_fit_request"}
# The gallery's configuration holds functions; Sphinx says it cannot cache them.
suppress_warnings = ["config.cache"]
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # numpydoc's Parameters sections say the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# The gallery: the quick examples run at build time and show their figures; the slow
# ones (their names not matching filename_pattern) are shown as code. The examples are
# command-line scripts: each is run with the arguments below, writing into a temporary
# folder, and the PNG files it writes there are the figures shown.
GALLERY_OUT = Path(tempfile.mkdtemp(prefix="drake_flowfield_gallery_"))
GALLERY_ARGS = {"compare_weightings": ["--letter", "B", "--out", "{out}"],
                "arc_demos": ["--out", "{out}/arc.npz", "--sweep", "270"]}


def _gallery_argv(gallery_conf, script_vars):
    stem = Path(script_vars["src_file"]).stem
    out = GALLERY_OUT / stem
    out.mkdir(exist_ok=True)
    return [a.replace("{out}", str(out)) for a in GALLERY_ARGS.get(stem, [])]


class _PngScraper:
    """The PNG files an example wrote into its output folder, as its figures."""

    seen = set()

    def __call__(self, block, block_vars, gallery_conf):
        from sphinx_gallery.scrapers import figure_rst

        stem = Path(block_vars["src_file"]).stem
        images = []
        for png in sorted((GALLERY_OUT / stem).glob("*.png")):
            if png in self.seen:
                continue
            self.seen.add(png)
            target = Path(next(block_vars["image_path_iterator"]))
            shutil.copyfile(png, target)
            images.append(str(target))
        return figure_rst(images, gallery_conf["src_dir"])

    def __repr__(self):             # a stable repr: Sphinx pickles the config
        return "_PngScraper()"


sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"(compare_weightings|arc_demos)\.py$",
    "ignore_pattern": r"(record_live|own_skill|pull_torque)\.py$",
    "download_all_examples": False,
    "remove_config_comments": True,
    "plot_gallery": "True",
    "reset_argv": _gallery_argv,
    "image_scrapers": ("matplotlib", _PngScraper()),
    "abort_on_example_error": True,
    "min_reported_time": 1000,
    "show_memory": False,
    "write_computation_times": False,
}
