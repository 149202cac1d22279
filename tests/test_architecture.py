"""Architecture rules, checked statically on the import graph of `cosim` and `agents`.

1. `agents` (the controllers) never imports `cosim` (the framework), at any level.
2. No import cycles among the modules of both packages (function-level imports included,
   `if TYPE_CHECKING:` imports excluded).
3. Every function-level import says why, with `# lazy: <reason>` on its line or the line above.

The checker functions take a root folder and package names, so the self-tests at the end run
them on small synthetic packages written into `tmp_path`.
"""

from __future__ import annotations

import ast
import io
import re
import textwrap
import tokenize
from collections import deque
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("cosim", "agents")
FRAMEWORK = "cosim"
CONTROLLERS = "agents"

#: `# lazy: <reason>` with a non-empty reason; may come after another comment on the same line.
LAZY_REASON = re.compile(r"#\s*lazy:\s*\S")

Graph = dict[str, dict[str, list["ImportRef"]]]


# --------------------------------------------------------------------------- model


@dataclass(frozen=True)
class SourceModule:
    """One module of the scanned packages: `a.b` for a/b/__init__.py, `a.b.c` for a/b/c.py."""

    name: str
    path: Path
    is_package: bool


@dataclass(frozen=True)
class ImportRef:
    """One imported name of one import statement, with relative imports made absolute."""

    module: str  # the importing module
    line: int
    end_line: int
    statement: str  # the statement, on one line
    base: str  # `a.b` for `import a.b` and for `from a.b import c`
    name: str | None  # `c` for `from a.b import c`; None for `import a.b`
    in_function: bool  # inside a function or method body: runs when called
    type_checking: bool  # under `if TYPE_CHECKING:`: never runs
    explained: bool  # carries a `# lazy: <reason>` comment

    @property
    def imported(self) -> str:
        """The full dotted name imported: `a.b` or `a.b.c`."""
        return f"{self.base}.{self.name}" if self.name else self.base

    @property
    def where(self) -> str:
        return f"{self.module}:{self.line}"


# --------------------------------------------------------------------------- scanning


def discover_modules(root: Path, packages: Sequence[str]) -> dict[str, SourceModule]:
    """Every module of `packages` (folders directly under `root`), by dotted name."""
    modules: dict[str, SourceModule] = {}
    for package in packages:
        folder = root / package
        if not (folder / "__init__.py").is_file():
            raise FileNotFoundError(f"package {package!r} not found: no {folder / '__init__.py'}")
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if any(part.startswith(".") or part == "__pycache__" for part in parts):
                continue
            is_package = parts[-1] == "__init__"
            name = ".".join(parts[:-1] if is_package else parts)
            modules[name] = SourceModule(name, path, is_package)
    return modules


def _comments(source: str) -> dict[int, str]:
    """Line number -> the comment on that line (real comments only, not `#` inside strings)."""
    comments: dict[int, str] = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            comments[token.start[0]] = token.string
    return comments


def _is_type_checking(test: ast.expr) -> bool:
    """`TYPE_CHECKING` or `typing.TYPE_CHECKING` (or any `x.TYPE_CHECKING`)."""
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _absolute_base(module: SourceModule, node: ast.ImportFrom) -> str:
    """The absolute module part of a (possibly relative) `from ... import`."""
    if not node.level:
        return node.module or ""
    package = module.name.split(".") if module.is_package else module.name.split(".")[:-1]
    if node.level - 1 > len(package) - 1:
        raise ValueError(f"{module.path}:{node.lineno}: relative import beyond the top-level package")
    anchor = package[: len(package) - (node.level - 1)]
    return ".".join(anchor + ([node.module] if node.module else []))


def module_imports(module: SourceModule) -> list[ImportRef]:
    """Every import of one module, each imported name on its own, in source order."""
    source = module.path.read_text(encoding="utf-8")
    try:
        tree = ast.parse(source, filename=str(module.path))
        comments = _comments(source)
    except (SyntaxError, tokenize.TokenError) as error:
        raise ValueError(f"{module.path}: cannot parse: {error}") from error
    lines = source.splitlines()

    def explained(node: ast.stmt) -> bool:
        own = range(node.lineno, (node.end_lineno or node.lineno) + 1)
        if any(LAZY_REASON.search(comments.get(line, "")) for line in own):
            return True
        above = node.lineno - 1  # a comment-only line directly above this run of imports
        while above >= 1 and lines[above - 1].lstrip().startswith(("from ", "import ")):
            above -= 1
        return (
            above >= 1
            and lines[above - 1].lstrip().startswith("#")
            and bool(LAZY_REASON.search(comments.get(above, "")))
        )

    refs: list[ImportRef] = []

    def visit(node: ast.AST, in_function: bool, type_checking: bool) -> None:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            common: dict[str, Any] = {
                "module": module.name,
                "line": node.lineno,
                "end_line": node.end_lineno or node.lineno,
                "statement": ast.unparse(node),
                "in_function": in_function,
                "type_checking": type_checking,
                "explained": explained(node),
            }
            if isinstance(node, ast.Import):
                refs.extend(ImportRef(base=alias.name, name=None, **common) for alias in node.names)
            else:
                base = _absolute_base(module, node)
                refs.extend(ImportRef(base=base, name=alias.name, **common) for alias in node.names)
            return
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.body:
                visit(child, in_function, True)
            for child in node.orelse:
                visit(child, in_function, type_checking)
            return
        inner = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner, type_checking)

    visit(tree, False, False)
    return refs


def collect_imports(root: Path, packages: Sequence[str]) -> tuple[dict[str, SourceModule], list[ImportRef]]:
    """The modules of `packages` and all their imports."""
    modules = discover_modules(root, packages)
    refs = [ref for module in modules.values() for ref in module_imports(module)]
    return modules, refs


# --------------------------------------------------------------------------- rule 1


def forbidden_imports(
    root: Path, packages: Sequence[str], importer: str, forbidden: str
) -> list[tuple[str, str, int]]:
    """(module, imported name, line) for every import of `forbidden` by a module of `importer`,
    wherever it is (module level, function, `if TYPE_CHECKING:`)."""
    _, refs = collect_imports(root, packages)
    return [
        (ref.module, ref.imported, ref.line)
        for ref in refs
        if (ref.module == importer or ref.module.startswith(importer + "."))
        and (ref.base == forbidden or ref.base.startswith(forbidden + "."))
    ]


# --------------------------------------------------------------------------- rule 2


def _within(module: str, package: str) -> bool:
    """True if `module` is `package` itself or one of its submodules (at any depth)."""
    return module == package or module.startswith(package + ".")


def import_targets(ref: ImportRef, modules: Mapping[str, SourceModule]) -> set[str]:
    """The scanned modules one import executes: its target and the target's parent packages,
    except the importer itself and its own ancestor packages (already running)."""
    full = ref.imported
    if ref.name and ref.name != "*" and full in modules:
        target: str | None = full  # `from a.b import c` with a module c
    else:
        parts = ref.base.split(".")
        target = next(
            (".".join(parts[:n]) for n in range(len(parts), 0, -1) if ".".join(parts[:n]) in modules),
            None,
        )
    if target is None:
        return set()
    targets = {target}
    parts = target.split(".")
    for n in range(1, len(parts)):
        parent = ".".join(parts[:n])
        if parent in modules and not _within(ref.module, parent):
            targets.add(parent)
    targets.discard(ref.module)
    return targets


def import_graph(root: Path, packages: Sequence[str]) -> Graph:
    """module -> imported module -> the imports making that edge. Counts module-level and
    function-level imports; skips those under `if TYPE_CHECKING:`."""
    modules, refs = collect_imports(root, packages)
    graph: Graph = {name: {} for name in modules}
    for ref in refs:
        if ref.type_checking:
            continue
        for target in import_targets(ref, modules):
            graph[ref.module].setdefault(target, []).append(ref)
    return graph


def strongly_connected_components(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative; each component sorted, in discovery order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def enter(node: str) -> Iterator[str]:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        return iter(sorted(graph.get(node, ())))

    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, enter(start))]
        while work:
            node, successors = work[-1]
            for succ in successors:
                if succ not in index:
                    work.append((succ, enter(succ)))
                    break
                if succ in on_stack:
                    low[node] = min(low[node], index[succ])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component: list[str] = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    components.append(sorted(component))
    return components


def find_cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """Every import cycle, as the sorted modules of a strongly connected component."""
    return sorted(c for c in strongly_connected_components(graph) if len(c) > 1)


def example_cycle(graph: Graph, members: Sequence[str]) -> list[str]:
    """One shortest cycle through `members[0]` inside the component, closed (first == last)."""
    start, allowed = members[0], set(members)
    came_from: dict[str, str] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for succ in sorted(graph[node]):
            if succ == start:
                path = [node]
                while path[-1] != start:
                    path.append(came_from[path[-1]])
                return [*reversed(path), start]
            if succ in allowed and succ not in came_from:
                came_from[succ] = node
                queue.append(succ)
    return list(members)


def _edge_label(refs: Sequence[ImportRef]) -> str:
    ref = refs[0]
    kind = " [function-level]" if ref.in_function else ""
    return f"line {ref.line}: {ref.statement}{kind}"


def describe_cycles(graph: Graph, cycles: Sequence[Sequence[str]]) -> str:
    """A readable report: each cycle's modules, one example loop, and every edge inside it."""
    out: list[str] = [f"{len(cycles)} import cycle(s):"]
    for number, members in enumerate(cycles, 1):
        allowed = set(members)
        loop = example_cycle(graph, members)
        out.append(f"\n[{number}] {len(members)} modules: {', '.join(members)}")
        out.append("    e.g. " + " -> ".join(loop))
        for a, b in pairwise(loop):
            out.append(f"         {a} -> {b}  ({_edge_label(graph[a][b])})")
        out.append("    all edges inside the cycle:")
        for a in members:
            for b in sorted(set(graph[a]) & allowed):
                out.append(f"      {a} -> {b}  ({_edge_label(graph[a][b])})")
    return "\n".join(out)


# --------------------------------------------------------------------------- rule 3


def unexplained_lazy_imports(root: Path, packages: Sequence[str]) -> list[str]:
    """`module:line: statement` for each function-level import without `# lazy: <reason>`."""
    _, refs = collect_imports(root, packages)
    seen: dict[tuple[str, int], str] = {}
    for ref in refs:
        if ref.in_function and not ref.explained:
            seen.setdefault((ref.module, ref.line), f"{ref.where}: {ref.statement}")
    return list(seen.values())


# --------------------------------------------------------------------------- the real code


def test_agents_do_not_import_cosim() -> None:
    found = forbidden_imports(REPO_ROOT, PACKAGES, importer=CONTROLLERS, forbidden=FRAMEWORK)
    report = "\n".join(f"  {module}:{line}: imports {name}" for module, name, line in found)
    assert not found, (
        f"{len(found)} import(s) of `{FRAMEWORK}` from `{CONTROLLERS}` "
        f"(controllers must not depend on the framework):\n{report}"
    )


def test_no_import_cycles() -> None:
    graph = import_graph(REPO_ROOT, PACKAGES)
    cycles = find_cycles(graph)
    assert not cycles, describe_cycles(graph, cycles)


def test_function_level_imports_say_why() -> None:
    found = unexplained_lazy_imports(REPO_ROOT, PACKAGES)
    report = "\n".join(f"  {line}" for line in found)
    assert not found, (
        f"{len(found)} function-level import(s) without a `# lazy: <reason>` comment "
        f"(on the same line or the line directly above):\n{report}"
    )


# --------------------------------------------------------------------------- self-tests


def write_tree(root: Path, files: Mapping[str, str]) -> Path:
    """Writes {relative path: source} under `root`; returns `root`."""
    for relative, source in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(source).lstrip("\n"), encoding="utf-8")
    return root


#: Shared by every synthetic tree: a framework `fw` and a controller package `ctl`, both clean.
BASE_TREE = {
    "fw/__init__.py": '"""Framework."""\n',
    "fw/core.py": "import json\n\nENGINE = json.dumps({})\n",
    "ctl/__init__.py": "",
    "ctl/helpers.py": "def helper() -> int:\n    return 1\n",
}


def checker_results(root: Path) -> tuple[list[tuple[str, str, int]], list[list[str]], list[str]]:
    packages = ("fw", "ctl")
    return (
        forbidden_imports(root, packages, importer="ctl", forbidden="fw"),
        find_cycles(import_graph(root, packages)),
        unexplained_lazy_imports(root, packages),
    )


def test_checker_clean_tree(tmp_path: Path) -> None:
    """Re-exporting __init__, TYPE_CHECKING back-import, explained lazy imports: no finding."""
    root = write_tree(tmp_path, {
        **BASE_TREE,
        # The package re-exports its submodule, which imports a sibling: the sibling's
        # parent-init edge impl -> fw.pkg must be skipped (fw.pkg is already running).
        "fw/pkg/__init__.py": "from fw.pkg.impl import run\n",
        "fw/pkg/impl.py": """
            from fw.pkg import helpers
            from fw.pkg.helpers import util


            def run() -> int:
                return util()
            """,
        "fw/pkg/helpers.py": """
            from __future__ import annotations

            from typing import TYPE_CHECKING

            if TYPE_CHECKING:
                from fw.pkg.impl import run  # never executed: no cycle
            else:
                run = None


            def util() -> int:
                # lazy: json is only needed here
                import json

                import fw.core  # noqa: F401  # lazy: the engine is heavy
                return len(json.dumps({}))
            """,
        "ctl/law.py": """
            \"\"\"Mentions `import fw` and `from fw import x` in a docstring only.\"\"\"
            from . import helpers
            from .helpers import helper
            import fwx_other_package

            TEXT = "from fw import core"
            """,
    })
    assert checker_results(root) == ([], [], [])


def test_checker_finds_cycle_through_package_init(tmp_path: Path) -> None:
    """fw.sub's __init__ re-exports fw.sub.a, which imports fw.other, which (lazily) imports
    fw.sub.b, so executes fw/sub/__init__.py: a cycle fw.sub -> fw.sub.a -> fw.other -> fw.sub."""
    root = write_tree(tmp_path, {
        **BASE_TREE,
        "fw/sub/__init__.py": "from fw.sub.a import A\n",
        "fw/sub/a.py": "import fw.other\n\nA = 1\n",
        "fw/sub/b.py": "from fw.sub.c import C\n\nB = 2\n",
        "fw/sub/c.py": "C = 3\n",
        "fw/other.py": """
            def load() -> int:
                from fw.sub.b import B  # lazy: keeps start-up light
                return B
            """,
    })
    assert checker_results(root) == ([], [["fw.other", "fw.sub", "fw.sub.a"]], [])
    graph = import_graph(root, ("fw", "ctl"))
    assert set(graph["fw.other"]) == {"fw.sub", "fw.sub.b"}  # parent-init edge, not to fw
    assert set(graph["fw.sub.b"]) == {"fw.sub.c"}  # no edge to its own package fw.sub
    report = describe_cycles(graph, find_cycles(graph))
    assert "fw.other -> fw.sub  (line 2: from fw.sub.b import B [function-level])" in report


def test_checker_finds_controllers_importing_framework(tmp_path: Path) -> None:
    root = write_tree(tmp_path, {
        **BASE_TREE,
        "ctl/law.py": """
            from __future__ import annotations

            from typing import TYPE_CHECKING

            from fw.core import ENGINE
            from ctl import helpers

            if TYPE_CHECKING:
                from fw import core


            def build() -> object:
                import fw.core as engine  # lazy: optional framework hook
                return engine
            """,
        "ctl/deep/__init__.py": "import fw\n",
    })
    assert checker_results(root) == (
        [
            ("ctl.deep", "fw", 1),
            ("ctl.law", "fw.core.ENGINE", 5),
            ("ctl.law", "fw.core", 9),
            ("ctl.law", "fw.core", 13),
        ],
        [],
        [],
    )


def test_checker_finds_unexplained_lazy_imports(tmp_path: Path) -> None:
    root = write_tree(tmp_path, {
        **BASE_TREE,
        "fw/tool.py": """
            import os  # lazy: module level, needs no reason


            def plain() -> None:
                import json


            class Widget:
                def method(self) -> None:
                    from fw import core  # lazy:


            def after_code() -> None:
                x = 1  # lazy: this comment belongs to the line above
                from fw.core import ENGINE


            def explained() -> None:
                # lazy: only this path needs it
                from fw.core import ENGINE
                import pickle  # lazy: rarely used
                from os import (  # lazy: multi-line is fine too
                    path,
                    sep,
                )
            """,
    })
    assert checker_results(root) == ([], [], [
        "fw.tool:5: import json",
        "fw.tool:10: from fw import core",
        "fw.tool:15: from fw.core import ENGINE",
    ])


def test_tarjan_components() -> None:
    graph = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": ["e"], "e": ["d"], "f": []}
    assert find_cycles(graph) == [["a", "b", "c"], ["d", "e"]]
    assert sorted(strongly_connected_components(graph)) == [["a", "b", "c"], ["d", "e"], ["f"]]
