"""The package list, which pyproject.toml cannot compute: every foldlab package, plus the two folders that
pyproject's ``package-dir`` ships inside it (configs/ and plugins/, as ``foldlab.share.configs`` and
``foldlab.share.plugins``). Everything else is in pyproject.toml."""

from setuptools import find_packages, setup

SHIPPED_FOLDERS = ["foldlab.share.configs", "foldlab.share.plugins"]

setup(packages=[*find_packages(include=["foldlab", "foldlab.*"]), *SHIPPED_FOLDERS])
