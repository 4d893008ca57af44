"""Which optcycle modules import which: the import circles, what the CLI reaches past ``optcycle.api``, and
the imports that run upward through the layers (issue 15 item 3).

    python tools/imports.py            # the report
    python tools/imports.py --json     # the same as data
    python tools/imports.py --edges    # every import edge, one a line

It reads ``optcycle/**.py`` with :mod:`ast` and runs none of it. Every ``import`` counts: at module level,
inside a function (``function``) and under ``if TYPE_CHECKING:`` (``typing``); relative imports are
resolved, ``from pkg import name`` is an edge to ``pkg.name`` when that is a module, and importing
``a.b.c`` from outside ``a.b`` also runs ``a.b``'s ``__init__`` (an edge to it). ``optcycle/__init__.py``
imports the API lazily (by name, at first use), so it is no edge. ``tests/test_layers.py`` asserts on
:func:`analyse`.
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "optcycle"

# The layers, bottom first; a module may import its own layer and those before it. LAYOUT.md's table with
# two departures the code has reasons for: the plate families (and the atomic file writes) sit below the
# problem schema, which validates a plate's parameters by its family; the multiple-shooting transcription
# (with its Runge-Kutta tableau and its named blocks of unknowns) sits below the simulator's analysis,
# whose AD monodromy is the transcription's, and below the NLP that is built on it. The stage's side
# (controller, setpoints) is model: the feedback law computes with the controller's arithmetic. The
# gallery builds on the layers below the API, which offers it (``optcycle.api.build_gallery``).
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("plates", "sampled", "files")),
    ("problem", ("problem",)),
    ("model", ("phases", "physics", "cycle", "feedback", "checks", "controller", "setpoints")),
    ("io", ("records", "result", "report", "progress", "transitionfile")),
    ("transcription", ("transcription", "rk8", "layout")),
    ("sim", ("simulator", "simrecords", "integrate", "analysis")),
    ("verify", ("verification", "montecarlo", "basin", "verdict")),
    ("design", ("optimize",)),
    ("sweep", ("continuation", "rangepoint", "ranges", "parallel", "transitions")),
    ("plots", ("plots",)),
    ("gallery", ("gallery",)),
    ("faces", ("api", "apifiles", "cli", "clicommon", "cliinspect", "clidesign", "cliparser", "__init__", "__main__")),
)
FORBIDDEN = {"plots": ("design",)}
"""Pairs the order alone allows but the roles do not: figures come from result files and the simulator."""

CLI = {f"{PACKAGE}.{m}" for m in ("cli", "clicommon", "cliinspect", "clidesign")}
"""The command line: the process (``cli``), its verbs and what they share."""
CLI_ALLOWED = CLI | {f"{PACKAGE}.{m}" for m in ("api", "cliparser", "progress", "report")}
"""What the command line may import: itself, the API, and its own presentation (the parser, the progress line
and the text of its reports). Everything else it reaches through ``optcycle.api``."""


@dataclass(frozen=True)
class Edge:
    src: str
    dst: str
    kind: str                # "module", "function" or "typing"
    line: int


@dataclass
class Analysis:
    modules: list[str]
    edges: list[Edge]
    cycles: list[list[str]] = field(default_factory=list)
    cycle_edges: list[Edge] = field(default_factory=list)
    cli_imports: list[Edge] = field(default_factory=list)
    upward: list[Edge] = field(default_factory=list)


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module: str) -> str:
    parts = module.split(".")
    first = parts[1] if len(parts) > 1 else "__init__"
    for name, members in LAYERS:
        if first in members:
            return name
    raise KeyError(f"{module}: in no layer of tools/imports.py's LAYERS; add it to one")


RANK = {name: k for k, (name, _) in enumerate(LAYERS)}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.Module):
    """(node, kind) of every import statement, walking into functions, classes and blocks (statements
    only: an import is never inside an expression)."""
    def walk(nodes, kind):
        for node in nodes:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                yield node, kind
                continue
            inner = "function" if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else kind
            if isinstance(node, ast.If) and _is_type_checking(node.test):
                yield from walk(node.body, "typing" if kind == "module" else kind)
                yield from walk(node.orelse, kind)
                continue
            for name in ("body", "orelse", "finalbody", "handlers", "cases"):
                block = getattr(node, name, None)
                if isinstance(block, list):
                    yield from walk(block, inner)
    yield from walk(tree.body, "module")


def _targets(src: str, is_pkg: bool, node: ast.Import | ast.ImportFrom, modules: set[str]) -> list[str]:
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        if node.level:
            base = src.split(".") if is_pkg else src.split(".")[:-1]
            base = base[:len(base) - (node.level - 1)]
            mod = ".".join(base + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        names = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod for a in node.names]
    out = []
    for name in names:
        while name and name not in modules:        # `import optcycle.a.b as x`, a name inside a module
            name = name.rpartition(".")[0]
        if name and name != PACKAGE:
            out.append(name)
    return out


def _parents(dst: str, src: str) -> list[str]:
    """The packages whose ``__init__`` importing ``dst`` runs, leaving out those ``src`` is inside."""
    parts = dst.split(".")
    pkgs = [".".join(parts[:k]) for k in range(2, len(parts))]
    return [p for p in pkgs if not (src == p or src.startswith(p + "."))]


def edges(root: Path = ROOT) -> tuple[list[str], list[Edge]]:
    files = sorted((root / PACKAGE).rglob("*.py"))
    modules = {module_name(f, root): f for f in files}
    found: dict[tuple[str, str], Edge] = {}
    order = {"module": 0, "typing": 1, "function": 2}
    for src, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node, kind in _imports(tree):
            for dst in _targets(src, path.name == "__init__.py", node, set(modules)):
                for d in [dst] + _parents(dst, src):
                    if d == src:
                        continue
                    e = Edge(src, d, kind, node.lineno)
                    old = found.get((src, d))
                    if old is None or order[kind] < order[old.kind]:
                        found[(src, d)] = e                   # the strongest import of the pair stands for it
    return sorted(modules), sorted(found.values(), key=lambda e: (e.src, e.dst))


def strongly_connected(nodes: list[str], edges: list[Edge]) -> list[list[str]]:
    """Tarjan's components of more than one module (each sorted, the list sorted)."""
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for e in edges:
        succ[e.src].append(e.dst)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(1000, 4 * len(nodes)))
    for n in nodes:
        if n not in index:
            visit(n)
    return sorted(out)


def analyse(root: Path = ROOT) -> Analysis:
    modules, es = edges(root)
    a = Analysis(modules, es)
    a.cycles = strongly_connected(modules, es)
    member = {m: k for k, comp in enumerate(a.cycles) for m in comp}
    a.cycle_edges = [e for e in es if e.src in member and member.get(e.dst) == member[e.src]]
    a.cli_imports = [e for e in es if e.src in CLI and e.dst not in CLI_ALLOWED]
    for e in es:
        src, dst = layer_of(e.src), layer_of(e.dst)
        if RANK[dst] > RANK[src] or dst in FORBIDDEN.get(src, ()):
            a.upward.append(e)
    return a


def _short(m: str) -> str:
    return m.removeprefix(PACKAGE + ".")


def report(a: Analysis) -> str:
    lines = [f"{len(a.modules)} modules, {len(a.edges)} import edges "
             f"({sum(e.kind == 'function' for e in a.edges)} function-level, "
             f"{sum(e.kind == 'typing' for e in a.edges)} under TYPE_CHECKING)", "",
             f"import cycles: {len(a.cycles)}"]
    for comp in a.cycles:
        lines.append("  " + " <-> ".join(_short(m) for m in comp))
        for e in a.cycle_edges:
            if e.src in comp:
                lines.append(f"    {_short(e.src)} -> {_short(e.dst)}  ({e.kind}, line {e.line})")
    lines += ["", f"cli*.py imports besides {', '.join(sorted(_short(m) for m in CLI_ALLOWED - CLI))}: "
                  f"{len(a.cli_imports)}"]
    lines += [f"  {_short(e.src)} -> {_short(e.dst)}  ({e.kind}, line {e.line})" for e in a.cli_imports]
    lines += ["", f"upward imports (layers bottom first: {', '.join(n for n, _ in LAYERS)}): {len(a.upward)}"]
    lines += [f"  {_short(e.src)} [{layer_of(e.src)}] -> {_short(e.dst)} [{layer_of(e.dst)}]  ({e.kind}, line {e.line})"
              for e in a.upward]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="the analysis as JSON")
    ap.add_argument("--edges", action="store_true", help="every import edge, one a line")
    args = ap.parse_args(argv)
    a = analyse()
    if args.json:
        def rows(es):
            return [vars(e) for e in es]
        print(json.dumps({"cycles": a.cycles, "cycle_edges": rows(a.cycle_edges), "cli_imports": rows(a.cli_imports),
                          "upward": rows(a.upward)}, indent=2))
    elif args.edges:
        print("\n".join(f"{_short(e.src)} -> {_short(e.dst)}  ({e.kind}, line {e.line})" for e in a.edges))
    else:
        print(report(a))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
