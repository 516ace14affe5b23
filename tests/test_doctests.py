"""The docstring examples of the model are tests too (networkx style)."""

import doctest
import importlib

import pytest

MODULES = [
    "mrtm.model",
    "mrtm.model.receipt",
    "mrtm.model.rules",
    "mrtm.model.system",
    "mrtm.model.connectivity",
    "mrtm.model.codegen",
    "mrtm.reference_impl.world",
]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0, f"{result.failed} doctest(s) failed in {name}"
