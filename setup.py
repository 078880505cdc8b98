"""Packaging: the code packages are found; two top-level folders are shipped inside them.

Everything else (metadata, dependencies, package data) is in pyproject.toml.
``models/`` (robot models with their package.xml) and ``examples/`` (scenario
files) stay at the top of the repository, where users look for them, and are
installed as ``drake_flowfield/models`` and ``drake_flowfield/examples``.
"""

from setuptools import find_namespace_packages, find_packages, setup

# models/ holds data only; its subfolders (one per robot) are listed as packages
# too, so that setuptools ships their files without warning.
MODELS = ["drake_flowfield.models"] + [
    f"drake_flowfield.models.{name}" for name in find_namespace_packages(where="models")]

setup(
    packages=find_packages(include=["drake_flowfield", "drake_flowfield.*"])
    + MODELS + ["drake_flowfield.examples"],
    package_dir={"drake_flowfield.models": "models", "drake_flowfield.examples": "examples"},
)
