"""The runnable examples in the docstrings of the engine packages are tests too."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import bezier
import cad
import models


def _modules() -> list[str]:
    out = []
    for pkg in (cad, bezier, models):
        out += [m.name for m in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + ".")]
    return sorted(out)


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
