"""Static checks of the package layout (ast only: nothing is imported or run).

- no import cycle among glrender's modules (imports anywhere in a module count);
- no dynamic imports (importlib.import_module, __import__) in glrender;
- no glrender module over MAX_LINES lines;
- tests and bench scripts never set attributes of glrender modules (pass options instead).
"""

import ast
from collections import deque
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "glrender"
MAX_LINES = 700


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def parse(path: Path) -> ast.AST:
    return ast.parse(path.read_text(), filename=str(path))


def imported_modules(name: str, tree: ast.AST) -> set:
    """glrender modules that `name` imports, at module level or inside functions."""
    package = name if MODULES[name].name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from . import x, from ..y import z
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            # `from pkg import x` imports the submodule pkg.x when there is one, else pkg.
            found.update(f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names)
    return {m for m in found if m in MODULES and m != name}


def find_cycles(graph: dict) -> list:
    """One shortest cycle through each module that is on a cycle, without repeats."""
    cycles = set()
    for start in sorted(graph):
        previous, queue = {}, deque([start])
        while queue:  # breadth first, back to `start`
            m = queue.popleft()
            if start in graph[m]:
                path = [m]
                while path[-1] != start:
                    path.append(previous[path[-1]])
                cycle = path[::-1]
                i = cycle.index(min(cycle))
                cycles.add(tuple(cycle[i:] + cycle[:i]))
                break
            for n in sorted(graph[m] - previous.keys()):
                previous[n] = m
                queue.append(n)
    return sorted(cycles)


def test_no_import_cycles():
    graph = {name: imported_modules(name, parse(path)) for name, path in MODULES.items()}
    cycles = find_cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c + c[:1]) for c in cycles)


def test_no_dynamic_imports():
    found = []
    for path in MODULES.values():
        for node in sorted(ast.walk(parse(path)), key=lambda n: getattr(n, "lineno", 0)):
            called = node.attr if isinstance(node, ast.Attribute) else node.id if isinstance(node, ast.Name) else None
            imported = (
                isinstance(node, ast.ImportFrom)
                and node.module == "importlib"
                and any(a.name == "import_module" for a in node.names)
            )
            if called in ("import_module", "__import__") or imported:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not found, "dynamic imports (import the module statically):\n" + "\n".join(found)


def test_no_module_is_too_long():
    long = {
        f"{p.relative_to(ROOT)}: {n} lines"
        for p in MODULES.values()
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines:\n" + "\n".join(sorted(long))


def glrender_names(tree: ast.AST) -> dict:
    """Local name -> dotted glrender name it is bound to, for every glrender import in a file."""
    names = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "glrender":
                    names[a.asname or "glrender"] = a.name if a.asname else "glrender"
        elif isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").split(".")[0] == "glrender":
            names.update({a.asname or a.name: f"{node.module}.{a.name}" for a in node.names})
    return names


def dotted(node, names: dict):
    """The glrender name an expression like `frame_plan` or `glrender.frame_plan` stands for."""
    if isinstance(node, ast.Name):
        return names.get(node.id)
    if isinstance(node, ast.Attribute) and (base := dotted(node.value, names)):
        return f"{base}.{node.attr}"
    return None


def module_mutations(path: Path) -> list:
    """`file:line: glrender.module.NAME` for each attribute of a glrender module set in the file."""
    tree = parse(path)
    names = glrender_names(tree)
    found = []
    for node in ast.walk(tree):
        targets = []
        if (
            isinstance(node, ast.Call)
            and len(node.args) >= 2
            and (
                isinstance(node.func, ast.Attribute)
                and node.func.attr in ("setattr", "delattr")
                or isinstance(node.func, ast.Name)
                and node.func.id in ("setattr", "delattr")
            )
        ):
            first, second = node.args[:2]
            attr = second.value if isinstance(second, ast.Constant) else "?"
            if isinstance(first, ast.Constant) and str(first.value).startswith("glrender."):
                targets.append(first.value)  # monkeypatch.setattr("glrender.x.NAME", value)
            elif (base := dotted(first, names)) and (isinstance(node.func, ast.Attribute) or base in MODULES):
                targets.append(f"{base}.{attr}")  # monkeypatch: any glrender name; setattr: modules
        elif isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign, ast.Delete)):
            for t in getattr(node, "targets", None) or [node.target]:
                for e in t.elts if isinstance(t, ast.Tuple) else [t]:
                    if isinstance(e, ast.Attribute) and dotted(e.value, names) in MODULES:
                        targets.append(f"{dotted(e.value, names)}.{e.attr}")  # module.NAME = value
        found += [f"{path.relative_to(ROOT)}:{node.lineno}: {t}" for t in targets]
    return found


def test_tests_and_bench_scripts_do_not_patch_glrender_modules():
    files = sorted((ROOT / "tests").glob("*.py")) + sorted((ROOT / "bench").glob("*.py"))
    found = [line for path in files for line in sorted(module_mutations(path), key=lambda s: int(s.split(":")[1]))]
    assert not found, "glrender module attributes set from outside (pass an option instead):\n" + "\n".join(found)
