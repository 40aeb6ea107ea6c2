"""The layer contract of the code (imports point one way) and documented public functions."""

import ast
import inspect
from pathlib import Path

import mubounds

ROOT = Path(__file__).resolve().parents[1]
# mubounds' modules and subpackages in layers (structures/results/errors → certificates → bounds → LTI
# helpers → sweeps, certificates over frequency, branch and bound → synthesis, simulation), and within the
# whole a total order: a module imports only modules before it.
LAYERS = [
    ["errors", "structure", "validation"],
    ["certificate", "duality", "balancing", "results"],
    ["frequency", "peak_search", "parallel", "upper", "lower"],
    ["axis", "sweep", "bnb", "wcperf", "sampled"],
    ["synthesis", "simulation"],
]
ORDER = {name: k for k, name in enumerate(n for layer in LAYERS for n in layer)}
# Within mubounds.synthesis, the same contract: a module imports only the modules before it.
SYNTHESIS = ["hinf", "dscale_fit", "dscalings", "reduction", "dk", "mixed", "direct", "minimax"]


def _imports(path: Path, package: str) -> set[str]:
    """Absolute names of everything ``path`` imports (relative imports resolved against ``package``)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                out.add(".".join(base + ([node.module] if node.module else [])))
            else:
                out.add(node.module or "")
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def _modules(top: str):
    for path in (ROOT / top).rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        package = ".".join(parts if path.name == "__init__.py" else parts[:-1])
        yield path, parts, package


def test_engine_layers_point_one_way():
    bad = []
    for path, parts, package in _modules("mubounds"):
        if len(parts) < 2 or parts[1] == "__init__":
            continue  # the package's own __init__ is the map of everything
        here = parts[1]
        assert here in ORDER, f"{here} is in no layer: add it to LAYERS"
        for target in _imports(path, package):
            t = target.split(".")
            if t[0] in ("shuttle", "experiments"):
                bad.append(f"{path.relative_to(ROOT)} imports {target} (the engine knows no aircraft, no study)")
            if t[0] != "mubounds" or len(t) < 2 or t[1] == here:
                continue
            there = t[1]
            if ORDER[there] > ORDER[here]:
                bad.append(f"{path.relative_to(ROOT)} imports {target}, which comes after it in LAYERS")
    assert not bad, "\n".join(bad)


def test_synthesis_modules_point_one_way():
    bad = []
    for path, parts, package in _modules("mubounds/synthesis"):
        if parts[-1] == "__init__":
            continue
        here = parts[2]
        assert here in SYNTHESIS, f"{here} is not in SYNTHESIS: add it"
        for target in _imports(path, package):
            t = target.split(".")
            if t[:2] != ["mubounds", "synthesis"] or len(t) < 3:
                continue
            if SYNTHESIS.index(t[2]) >= SYNTHESIS.index(here):
                bad.append(f"{path.relative_to(ROOT)} imports {target}, which is not before it in SYNTHESIS")
    assert not bad, "\n".join(bad)


def test_the_model_does_not_import_the_study():
    bad = [f"{p.relative_to(ROOT)} imports {t}" for p, _, pkg in _modules("shuttle") for t in _imports(p, pkg)
           if t.split(".")[0] == "experiments"]
    assert not bad, "\n".join(bad)


def test_every_public_function_documents_its_parameters():
    missing = []
    for name in mubounds.__all__:
        obj = getattr(mubounds, name)
        if inspect.isfunction(obj):
            doc = inspect.getdoc(obj) or ""
            missing += [f"{name}({p})" for p in inspect.signature(obj).parameters if p not in doc]
    assert not missing, missing


def test_every_module_declares_its_public_names():
    """``__all__`` in every module of the three packages, and every name in it exists."""
    import importlib

    root = Path(__file__).resolve().parent.parent
    for pkg in ("mubounds", "shuttle", "experiments"):
        for path in sorted((root / pkg).rglob("*.py")):
            if path.name == "__main__.py":
                continue
            rel = path.relative_to(root).with_suffix("")
            name = ".".join(rel.parts[:-1] if path.name == "__init__.py" else rel.parts)
            if name == "experiments":
                continue  # the package's map only (its modules are the analyses)
            mod = importlib.import_module(name)
            assert hasattr(mod, "__all__"), name
            missing = [n for n in mod.__all__ if not hasattr(mod, n)]
            assert not missing, (name, missing)
