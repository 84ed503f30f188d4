"""The floor plan holds: every import runs downward through the layers of docs/architecture.md,
and no files import each other in a circle (imports inside functions count too)."""
from __future__ import annotations

import ast
import fnmatch
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def package_dirs() -> dict[str, Path]:
    """Package name -> folder, from pyproject.toml's package mapping."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    dirs = {pkg: ROOT / pkg.replace(".", "/") for pkg in cfg["packages"]}
    dirs.update({pkg: ROOT / folder for pkg, folder in cfg.get("package-dir", {}).items()})
    return dirs


def layers() -> list[tuple[int, str]]:
    text = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"```layers\n(.*?)```", text, re.S).group(1)
    return [(int(level), pattern) for level, pattern in (line.split() for line in block.splitlines() if line.strip())]


def layer_of(rel: str, table) -> int | None:
    return next((level for level, pattern in table if fnmatch.fnmatchcase(rel, pattern)), None)


def source_files() -> list[Path]:
    files = [p for d in ("analysis", "shearcell", "scripts", "bench", "rules", "workflow")
             for p in (ROOT / d).glob("*") if p.suffix in (".py", ".smk")]
    return sorted(files + [ROOT / "Snakefile"])


def module_of(path: Path, dirs: dict[str, Path]) -> tuple[str | None, bool]:
    """(module name, is a package) of a file inside a mapped package; (None, False) elsewhere."""
    for pkg, folder in sorted(dirs.items(), key=lambda kv: -len(str(kv[1]))):
        if path.parent == folder:
            return (pkg, True) if path.stem == "__init__" else (f"{pkg}.{path.stem}", False)
    return None, False


def file_of(module: str, dirs: dict[str, Path]) -> Path | None:
    if module in dirs:
        init = dirs[module] / "__init__.py"
        return init if init.exists() else None
    parent, _, leaf = module.rpartition(".")
    if parent in dirs and (dirs[parent] / f"{leaf}.py").exists():
        return dirs[parent] / f"{leaf}.py"
    return None


def imports_of(path: Path, dirs) -> set[Path]:
    """Project files that ``path`` imports, anywhere in it."""
    text = path.read_text()
    if path.suffix == ".py":
        tree = ast.parse(text, str(path))
    else:   # Snakemake files: their Python import lines
        lines = [ln.strip() for ln in text.splitlines() if re.match(r"\s*(from \S+ import |import )", ln)]
        tree = ast.parse("\n".join(ln for ln in lines if not ln.endswith(("(", "\\"))))
    me, is_pkg = module_of(path, dirs)
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                assert me is not None, f"{path}: a relative import outside a package"
                base = me if is_pkg else me.rpartition(".")[0]
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module
            names.add(mod)
            names.update(f"{mod}.{a.name}" for a in node.names)   # from pkg import module
    found = set()
    for name in names:
        target = file_of(name, dirs)
        if target is None and "." in name:
            target = file_of(name.rpartition(".")[0], dirs) if file_of(name, dirs) is None else None
        if target is not None and target != path:
            found.add(target)
    return found


def graph():
    dirs = package_dirs()
    return {p: imports_of(p, dirs) for p in source_files()}


def test_every_file_has_a_layer():
    table = layers()
    missing = [str(p.relative_to(ROOT)) for p in source_files() if layer_of(str(p.relative_to(ROOT)), table) is None]
    assert not missing, f"files that docs/architecture.md does not place in a layer: {missing}"


def test_imports_run_downward():
    table = layers()
    upward = []
    for src, targets in graph().items():
        ls = layer_of(str(src.relative_to(ROOT)), table)
        for t in targets:
            lt = layer_of(str(t.relative_to(ROOT)), table)
            if lt is None or lt > ls:
                upward.append(f"{src.relative_to(ROOT)} (layer {ls}) imports {t.relative_to(ROOT)} (layer {lt})")
    assert not upward, "imports that run upward:\n" + "\n".join(sorted(upward))


def test_no_circles():
    g = graph()
    index: dict = {}
    low: dict = {}
    stack: list = []
    on: set = set()
    circles = []

    def visit(v):                       # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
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
                circles.append(sorted(str(c.relative_to(ROOT)) for c in comp))

    for v in list(g):
        if v not in index:
            visit(v)
    assert not circles, f"circles of imports: {circles}"


def test_the_reader_sees_imports():
    """The import reader itself: it resolves relative imports through the package mapping."""
    g = graph()
    driver = ROOT / "analysis" / "driver.py"
    assert ROOT / "analysis" / "readers.py" in g[driver]
    assert ROOT / "analysis" / "driver.py" in g[ROOT / "shearcell" / "cli_analyse.py"]
    assert ROOT / "shearcell" / "deck.py" in g[ROOT / "Snakefile"]


def test_nothing_points_outside_the_repository():
    """The physics contract and the engine facts the code cites are in docs/ (no path outside)."""
    import subprocess
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    outside = re.compile(r"\.\./shared|(?<![\w/])(?:PHYSICS|ENGINES|HPC)\.md")
    found = [f"{f}:{n}" for f in files if (ROOT / f).suffix in (".py", ".smk", ".j2", ".cpp", ".yaml", ".md", ".sh")
             or f in ("Snakefile", "Makefile")
             for n, line in enumerate((ROOT / f).read_text(errors="replace").splitlines(), 1) if outside.search(line)]
    assert not found, f"references outside the repository: {found[:10]}"
