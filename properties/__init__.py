"""mrtm.properties: the property catalog and its checkers (Hypothesis, z3, BFS).

Imports only :mod:`mrtm.model`.  The entry point is :func:`check`, a pure data API:
it returns a :class:`Report` with one :class:`Verdict` per property.
"""

import sys
import types
from typing import Any

from .catalog import CATALOG, Property, get_property, property_names

#: The checkers' names, loaded on first use: they import Hypothesis and z3 (a second),
#: which the command line's parsers (property names only) must not wait for.
_LAZY = {
    **dict.fromkeys(
        (
            "Counterexample", "Report", "Verdict", "check", "expected_verdicts",
            "load_manifest", "manifest_key", "mismatches", "replay_violation",
            "report_to_dict", "resolve_target", "state_drift",
        ),
        "check",
    ),
    "clause_results": "clauses",
}  # fmt: skip


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


class _Package(types.ModuleType):
    """``mrtm.properties.check`` is the function: importing the submodule of that
    name must not rebind the package's attribute to the module (the import system
    does, after the submodule has run)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _LAZY and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


__all__ = [
    "CATALOG",
    "Counterexample",
    "Property",
    "Report",
    "Verdict",
    "check",
    "clause_results",
    "expected_verdicts",
    "get_property",
    "load_manifest",
    "manifest_key",
    "mismatches",
    "property_names",
    "replay_violation",
    "report_to_dict",
    "resolve_target",
    "state_drift",
]
