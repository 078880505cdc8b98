"""Packaging: the code packages are found; two top-level folders are shipped inside them.

Everything else (metadata, dependencies, package data) is in pyproject.toml.
``models/`` (robot models with their package.xml) and ``examples/`` (scenario
files) stay at the top of the repository, where users look for them, and are
installed as ``drake_flowfield/models`` and ``drake_flowfield/examples``.
"""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["drake_flowfield", "drake_flowfield.*"])
    + ["drake_flowfield.models", "drake_flowfield.examples"],
    package_dir={"drake_flowfield.models": "models", "drake_flowfield.examples": "examples"},
)
