"""The examples in the package's docstrings run, and print what they say (``doctest``): an example
that has gone stale fails here instead of misleading a reader."""
from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import pyraster

# ``__main__`` modules run their command line on import.
_MODULES = sorted(m.name for m in pkgutil.walk_packages(pyraster.__path__, "pyraster.")
                  if not m.name.endswith("__main__"))


def _with_examples() -> list[str]:
    finder = doctest.DocTestFinder()
    out = []
    for name in _MODULES:
        mod = importlib.import_module(name)
        if any(t.examples for t in finder.find(mod, name)):
            out.append(name)
    return out


@pytest.mark.parametrize("name", _with_examples())
def test_docstring_examples_run(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"
