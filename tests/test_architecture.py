"""The package map of docs/architecture.md, held against the code: which package may import
which, which stay renderer-free, and that no package imports another's private names.

Imports inside functions count as much as those at the top of a module: a lazy import of the
renderer is still an import of the renderer."""

import ast
from pathlib import Path
import re

import pytest

ROOT = Path(__file__).resolve().parents[1] / "lashgen"
MAP = ROOT.parent / "docs" / "architecture.md"
RENDERERS = {"mitsuba", "drjit"}


def read_map(text):
    """The package map of docs/architecture.md, its one source: {package: (may import, files
    that may use a renderer: 'all', or a set of file names)} from the table, and the shared
    modules from the list under it."""
    table = {}
    for pkg, imports, renderer in re.findall(r"^\| `lashgen\.(\w+)` \| .* \| ([^|]*) \| ([^|]*) \|$", text, re.M):
        allowed = {n.strip() for n in imports.split(",")} - {"—", ""}
        renderer = renderer.strip()
        files = "all" if renderer == "yes" else set() if renderer == "no" else set(re.findall(r"`([\w.]+)`", renderer))
        assert renderer in ("yes", "no") or (renderer.startswith("only") and files), f"{MAP}: renderer {renderer!r}"
        table[pkg] = (allowed, files)
    section = text[text.index("Shared modules at the top level"):]
    shared = re.findall(r"^- `(\w+)`:", section.split("\n\n`lashgen.cli`")[0], re.M)
    first = re.search(r"but the first (\w+)", section).group(1)
    base = shared[:{"three": 3, "four": 4, "five": 5, "six": 6}[first]]
    return table, set(shared), set(base)


# the shared modules, and those of them every shared module may import (the first few of the list)
TABLE, SHARED, SHARED_BASE = read_map(MAP.read_text(encoding="utf-8"))
ALLOWED = {pkg: allowed for pkg, (allowed, _) in TABLE.items()}


def _imports(path):
    """(module, names) of every import in the file, relative imports resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = ".".join(("lashgen",) + path.relative_to(ROOT).parent.parts)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, []
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([module] if module else []))
            yield module, [a.name for a in node.names]


def _package_of(path):
    rel = path.relative_to(ROOT)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _files():
    return sorted(p for p in ROOT.rglob("*.py") if "static" not in p.parts)


def test_every_package_is_on_the_map():
    packages = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    missing = packages - set(ALLOWED) - SHARED
    assert not missing, f"add {sorted(missing)} to docs/architecture.md and ALLOWED here"


@pytest.mark.parametrize("path", _files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_follow_the_map(path):
    own = _package_of(path)
    if own not in ALLOWED:  # shared modules and the CLI on top
        if own in SHARED:
            for module, _ in _imports(path):
                parts = module.split(".")
                if parts[0] == "lashgen" and len(parts) > 1:
                    assert parts[1] in SHARED_BASE, \
                        f"{path}: shared module imports {module}"
        return
    for module, names in _imports(path):
        parts = module.split(".")
        if parts[0] != "lashgen" or len(parts) < 2 or parts[1] in SHARED or parts[1] == own:
            continue
        assert parts[1] in ALLOWED[own], f"{path.relative_to(ROOT)} imports {module}: {own} may import " \
                                         f"{sorted(ALLOWED[own]) or 'no other package'}"


@pytest.mark.parametrize("path", _files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_package_imports_another_packages_private_names(path):
    own = _package_of(path)
    for module, names in _imports(path):
        parts = module.split(".")
        if parts[0] != "lashgen" or len(parts) < 2 or parts[1] == own:
            continue
        private = [n for n in names if n.startswith("_")]
        assert not private, f"{path.relative_to(ROOT)} imports private {private} from {module}"


def _renderer_free_files():
    """Files that must never import a renderer: the shared modules, and every file of a
    package the table marks 'no', or all but the files it names."""
    out = [ROOT / f"{name}.py" for name in sorted(SHARED) if (ROOT / f"{name}.py").exists()]
    for pkg, (_, files) in sorted(TABLE.items()):
        if files != "all":
            out += [p for p in sorted((ROOT / pkg).rglob("*.py")) if p.name not in files and "static" not in p.parts]
    return out


def test_the_map_names_every_package_and_every_renderer_file_it_excepts():
    assert {"eye", "model", "render", "synth", "segment"} <= set(TABLE) and {"errors", "image", "progress"} <= SHARED
    for pkg, (_, files) in TABLE.items():
        if files != "all":
            for name in files:
                assert (ROOT / pkg / name).is_file(), f"{MAP}: {pkg} names {name}, which does not exist"


@pytest.mark.parametrize("path", _renderer_free_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_renderer_free_code_never_imports_a_renderer(path):
    for module, _ in _imports(path):
        parts = module.split(".")
        assert parts[0] not in RENDERERS, f"{path.relative_to(ROOT)} imports {module}"
        assert parts[:2] != ["lashgen", "render"], f"{path.relative_to(ROOT)} imports {module}"
        assert parts[:3] != ["lashgen", "capture", "run"], f"{path.relative_to(ROOT)} imports {module}"


def test_every_package_and_its_data_is_installed():
    """pyproject's package list names every package folder, so a non-editable install (the
    README's first command) holds them all, and every data folder is in package-data."""
    import tomllib

    cfg = tomllib.loads((ROOT.parent / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    folders = {".".join(("lashgen",) + p.relative_to(ROOT).parts) for p in ROOT.rglob("*")
               if p.is_dir() and any(p.glob("*.py")) and "__pycache__" not in p.parts}
    assert folders <= listed, f"add {sorted(folders - listed)} to [tool.setuptools] packages in pyproject.toml"
    for folder in folders:
        assert (ROOT.parent / folder.replace(".", "/") / "__init__.py").exists(), f"{folder} has no __init__.py"
    data = cfg["package-data"]
    for sub in (ROOT.parent / "scenes").iterdir():
        if sub.is_dir() and any(sub.glob("*.json")):
            assert f"{sub.name}/*.json" in data["lashgen.scenes"], f"scenes/{sub.name} is not in package-data"
