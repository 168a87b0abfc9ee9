"""The package map of docs/architecture.md, held against the code: which package may import
which, which stay renderer-free, and that no package imports another's private names.

Imports inside functions count as much as those at the top of a module: a lazy import of the
renderer is still an import of the renderer."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "lashgen"

# modules at the top level that every package may use
SHARED = {"errors", "fileio", "validate", "camera", "image", "photo", "progress", "seeds", "polyline", "scenes"}

# package -> the packages it may import (docs/architecture.md)
ALLOWED = {
    "eye": set(),
    "model": {"eye"},
    "estimate": {"eye", "model"},
    "capture": {"eye", "model", "render"},
    "reconstruct": {"capture", "eye", "model", "segment"},
    "appearance": {"capture", "eye", "model", "render"},
    "render": {"eye", "model"},
    "synth": {"eye", "model", "render"},
    "data": {"synth", "model"},
    "segment": {"data", "synth", "model", "capture", "render"},
    "edit": {"eye", "model", "render", "estimate", "capture"},
}

# never import a renderer (files relative to lashgen/, or whole packages)
RENDERER_FREE = ["eye", "model", "estimate", "reconstruct", "capture/format.py", "camera.py", "image.py",
                 "fileio.py", "validate.py", "errors.py", "seeds.py", "polyline.py", "photo.py", "segment/infer.py", "segment/eyes.py", "segment/crops.py", "edit/session.py",
                 "edit/server.py", "edit/commands.py", "edit/browser.py"]
RENDERERS = {"mitsuba", "drjit"}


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
                    assert parts[1] in {"errors", "fileio", "validate", "image"}, \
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
    out = []
    for entry in RENDERER_FREE:
        p = ROOT / entry
        out += sorted(p.rglob("*.py")) if p.is_dir() else [p] if p.exists() else []
    return out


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
