"""Sphinx configuration of the API reference (built from the docstrings).

Build: ``python -m sphinx -W --keep-going -b html docs/api build/api`` (CI does, warnings are
errors). The pages list the stable names of the library: the entry point ``analysis``, the
certification kernels ``analysis.certify``, missions, planning, FMUs and the shipped resources.
"""

from __future__ import annotations

project = "fleetcert"
author = "the fleetcert authors"
copyright = "2026, the fleetcert authors"
extensions = ["sphinx.ext.autodoc", "numpydoc"]
exclude_patterns = ["_build"]
root_doc = "index"

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "imported-members": True}
# the docstrings are prose in the thesis's notation, not numpydoc sections: render them as
# written, without numpydoc's section validation or class-member tables
numpydoc_show_class_members = False
numpydoc_validation_checks: set[str] = set()
numpydoc_xref_param_type = False
html_theme = "alabaster"
nitpicky = False
