"""Not code: this file makes ``configs/`` the package ``foldlab.share.configs`` in an install (pyproject's
``package-dir``), so that the YAML files beside it ship with foldlab and resolve by name
(``foldlab configs``)."""
