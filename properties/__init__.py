"""mrtm.properties: the property catalog and its checkers (Hypothesis, z3, BFS).

Imports only :mod:`mrtm.model`.  The entry point is :func:`check`, a pure data API:
it returns a :class:`Report` with one :class:`Verdict` per property.
"""

from .catalog import CATALOG, Property, get_property, property_names
from .check import (
    Counterexample,
    Report,
    Verdict,
    check,
    expected_verdicts,
    load_manifest,
    manifest_key,
    mismatches,
    replay_violation,
    report_to_dict,
    resolve_target,
    state_drift,
)
from .clauses import clause_results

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
