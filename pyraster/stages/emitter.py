"""Generated code as data: pieces of statements, the names they define and read, and the emitter.

Stage: none at draw time; the building material of the two generated kernels (the vertex kernel
and the tile kernel, ``frontend/codegen.py``; blending, ``targets/blend.py``). A generator of a
sub-stage returns a ``Code``: its statements at a *relative* indent (a ``Block`` nests its body
one level deeper), the names it assigns (``defines``) and the names it reads before assigning them
(``reads``), both found by parsing the statements, so they cannot drift from the code. Pieces
concatenate with ``+`` in execution order.

``emit`` is the only code that indents: it writes a piece at a given indent, each ``Block`` one
``INDENT`` further in. ``fill`` places pieces into a kernel template (``raster.RASTER_TEMPLATE``)
at the indent of each placeholder line and checks the data flow first: every name a piece reads
must be defined by the template above the placeholder, by a piece placed before it, or be one of
the module's globals, else it raises (a misplaced piece would otherwise read a stale value of the
previous pixel, which Numba accepts).

Not here: what any piece computes (the generators), the template itself (``raster.py``).
"""
from __future__ import annotations

import ast
import builtins
import dataclasses
import re
from typing import AbstractSet, Mapping, Union

__all__ = ["INDENT", "Block", "Code", "block", "code", "emit", "fill", "check_reads", "BUILTIN_NAMES"]

INDENT = "    "  # one nesting level, as PEP 8; generators never write indents of their own
BUILTIN_NAMES = frozenset(dir(builtins))  # float, min, max, range...: always there to read


@dataclasses.dataclass(frozen=True)
class Block:
    """A compound statement: ``head`` (``"if cv == 0:"``, ``"for s in range(4):"``) and its body,
    statements or nested blocks, emitted one level deeper."""
    head: str
    body: tuple[Line, ...]


Line = Union[str, Block]  # a statement (or a comment), possibly over several physical lines


def block(head: str, *body: Line) -> Block:
    return Block(head, tuple(body))


@dataclasses.dataclass(frozen=True)
class Code:
    """A piece of a kernel: ``lines`` at a relative indent, the names it ``defines`` (assigns
    anywhere in it) and the names it ``reads`` before assigning them (globals included)."""
    lines: tuple[Line, ...] = ()
    defines: frozenset[str] = frozenset()
    reads: frozenset[str] = frozenset()

    def __add__(self, other: Code) -> Code:
        """This piece, then ``other``: what ``other`` reads that this one defines is no read."""
        return Code(self.lines + other.lines, self.defines | other.defines,
                    self.reads | (other.reads - self.defines))

    def __bool__(self) -> bool:
        return bool(self.lines)


def code(*lines: Line, title: str = "") -> Code:
    """A piece made of ``lines``, with its names found by parsing them. ``title`` becomes a
    comment line above them (none for an empty piece, which emits nothing)."""
    if not lines:
        return Code()
    flow = _Flow()
    flow.visit(ast.parse("\n".join(emit(lines))))
    head = (f"# {title}",) if title else ()
    return Code(head + tuple(lines), frozenset(flow.defined), frozenset(flow.reads))


def emit(lines: tuple[Line, ...] | list[Line], indent: str = "") -> list[str]:
    """The physical lines of ``lines`` at ``indent``, each block's body one ``INDENT`` further;
    blank lines stay blank (as ``textwrap.indent``)."""
    out = []
    for line in lines:
        if isinstance(line, Block):
            out.append(indent + line.head)
            out += emit(line.body, indent + INDENT)
        else:
            out += [indent + x if x.strip() else x for x in line.split("\n")]
    return out


class _Flow(ast.NodeVisitor):
    """Names assigned, and names read before any assignment, in execution order (straight-line
    code, loops and branches taken as written: a name assigned in a branch counts as defined)."""

    def __init__(self) -> None:
        self.defined: set[str] = set()
        self.reads: set[str] = set()
        self.marks: dict[str, frozenset[str]] = {}  # placeholder -> names defined above it

    def visit_Name(self, node: ast.Name) -> None:
        if isinstance(node.ctx, ast.Store):
            self.defined.add(node.id)
        elif node.id not in self.defined:
            self.reads.add(node.id)

    def visit_arg(self, node: ast.arg) -> None:
        self.defined.add(node.arg)

    def visit_Assign(self, node: ast.Assign) -> None:
        self.visit(node.value)  # the value is read before the targets are bound
        for t in node.targets:
            self.visit(t)

    def visit_AugAssign(self, node: ast.AugAssign) -> None:
        self.visit(node.value)
        if isinstance(node.target, ast.Name) and node.target.id not in self.defined:
            self.reads.add(node.target.id)  # x += 1 reads x
        self.visit(node.target)

    def visit_For(self, node: ast.For) -> None:
        self.visit(node.iter)
        self.visit(node.target)
        for stmt in node.body + node.orelse:
            self.visit(stmt)

    def visit_Expr(self, node: ast.Expr) -> None:
        v = node.value
        if isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and v.func.id.startswith(_MARK):
            self.marks[v.func.id[len(_MARK):]] = frozenset(self.defined)
        else:
            self.generic_visit(node)


_MARK = "__pr_slot_"
_SLOT = re.compile(r"^( *)\{(\w+)\}\n", re.M)  # a placeholder: alone on its line, at its indent


def fill(template: str, slots: Mapping[str, Code], known: AbstractSet[str]) -> str:
    """``template`` with each placeholder line ``{name}`` replaced by ``slots[name]`` emitted at
    the placeholder's indent (an empty piece leaves no line). Before that, each piece's reads are
    checked against the names defined above it: by the template (its parameters included), by
    the pieces of earlier placeholders, or in ``known`` (the module's globals; builtins are
    always known). Raises ValueError naming the piece and the names it would read undefined."""
    order = [m.group(2) for m in _SLOT.finditer(template)]
    if sorted(order) != sorted(slots):
        raise ValueError(f"the template's placeholders are {order}, the pieces {sorted(slots)}")
    flow = _Flow()
    flow.visit(ast.parse(_SLOT.sub(lambda m: f"{m.group(1)}{_MARK}{m.group(2)}()\n", template)))
    placed: set[str] = set()
    for name in order:
        missing = slots[name].reads - flow.marks[name] - placed - known - BUILTIN_NAMES
        if missing:
            raise ValueError(f"the code for {{{name}}} reads {sorted(missing)}, which nothing "
                             "defines before it")
        placed |= slots[name].defines
    return _SLOT.sub(lambda m: "".join(x + "\n" for x in emit(slots[m.group(2)].lines, m.group(1))),
                     template)


def check_reads(piece: Code, known: AbstractSet[str], what: str) -> None:
    """Raise ValueError when ``piece`` reads a name that is neither defined in it, in ``known``
    nor a builtin (for code emitted whole, without a template)."""
    missing = piece.reads - known - BUILTIN_NAMES
    if missing:
        raise ValueError(f"{what} reads {sorted(missing)}, which nothing defines")
