"""The emitter of generated code (``stages/emitter.py``) and the names table of the tile kernel.

Pieces of code know the names they define and read; the emitter indents them, one level per
block, and places them into a template only if each reads names defined before it. Every name
that the tile kernels of tests/test_codegen.py's states assign is in the table of
``raster.py``'s docstring.
"""
from __future__ import annotations

import ast
import re

import pytest
from test_codegen import STATES, generated_module

from pyraster.stages import raster
from pyraster.stages.emitter import Code, block, code, emit, fill


def _table_patterns() -> list[re.Pattern]:
    """The names of raster.py's table, ``{x}`` standing for a number."""
    table = raster.__doc__.split("Names of the tile kernel")[1]
    rows = table.split("\n==")[2].splitlines()[1:]  # between the second and third rule
    names = [n.strip() for row in rows if row.strip() for n in re.split(r"\s{2,}", row)[0].split(",")]
    return [re.compile(re.sub(r"\\\{\w+\\\}", r"\\d+", re.escape(n))) for n in names]


@pytest.mark.parametrize("state", sorted(STATES))
def test_every_name_the_tile_kernel_assigns_is_in_the_table(state):
    kernel = next(n for n in ast.walk(ast.parse(generated_module(state)))
                  if isinstance(n, ast.FunctionDef) and n.name == "_pr_raster")
    assigned = {n.id for n in ast.walk(kernel) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
    patterns = _table_patterns()
    assert len(patterns) > 100
    missing = sorted(n for n in assigned if not any(p.fullmatch(n) for p in patterns))
    assert missing == [], f"names missing from the table in raster.py's docstring: {missing}"


def test_a_piece_knows_the_names_it_defines_and_reads():
    c = code("a = b + 1", block("if a > c:", "d = a", "a += e"), "f = d")
    assert c.defines == {"a", "d", "f"} and c.reads == {"b", "c", "e"}
    assert (code("x = 1") + code("y = x + z")).reads == {"z"}
    assert code("x += 1").reads == {"x"} and not code()


def test_the_emitter_indents_each_block_one_level():
    c = code("m = 3", block("for s in range(4):", block("if (m >> s) & 1:", "x = s")), title="stores")
    assert emit(c.lines, "  ") == ["  # stores", "  m = 3", "  for s in range(4):", "      if (m >> s) & 1:",
                                   "          x = s"]


def test_fill_places_pieces_at_their_placeholder_and_checks_what_they_read():
    template = "def k(a):\n    {first}\n    b = a\n    for i in range(b):\n        {second}\n"
    got = fill(template, {"first": code("c = a"), "second": code("d = b + c + i")}, set())
    assert got == "def k(a):\n    c = a\n    b = a\n    for i in range(b):\n        d = b + c + i\n"
    assert fill(template, {"first": Code(), "second": code("d = g")}, {"g"}).count("\n") == 4
    with pytest.raises(ValueError, match=r"\{first\} reads \['b'\]"):  # b comes later
        fill(template, {"first": code("c = b"), "second": Code()}, set())
    with pytest.raises(ValueError, match="placeholders"):
        fill(template, {"first": Code()}, set())
