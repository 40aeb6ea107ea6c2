"""Where the study's numbers come from: the software environment, the code revision and the controller files.

The H∞ central controller near the optimal γ is ill-conditioned, so the same code on another LAPACK/BLAS
build or CPU kernel moves its coefficients (and the μ peaks computed with it) in the last digits
(docs/decisions/0009); a number is only reproducible together with this record. ``python -m shuttle``
prints it and the study writes it to ``summary.json`` and the report.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

__all__ = ["PACKAGES", "package_versions", "blas_info", "git_revision", "controller_files", "provenance",
           "describe"]

#: The packages whose versions can change a number of the study.
PACKAGES = ("numpy", "scipy", "slycot", "control", "clarabel", "cvxpy", "matplotlib", "mubounds")

_ROOT = Path(__file__).resolve().parent.parent
_DATA = Path(__file__).resolve().parent / "data"


def package_versions(names=PACKAGES) -> dict[str, str]:
    """``{package: version}`` as installed (``"not installed"`` for a missing one)."""
    out = {}
    for n in names:
        try:
            out[n] = version(n)
        except PackageNotFoundError:
            out[n] = "not installed"
    return out


def blas_info() -> str:
    """The BLAS numpy was built against (its rounding differs between builds and CPU kernels)."""
    import numpy as np
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        text = f"{blas.get('name', '?')} {blas.get('version', '?')}"
    except Exception:  # noqa: BLE001 - numpy's config layout is not a stable API; provenance only
        text = "unknown"
    core = os.environ.get("OPENBLAS_CORETYPE")
    return f"{text} (OPENBLAS_CORETYPE={core})" if core else text


def git_revision(path: Path = _ROOT) -> dict | None:
    """``{"commit": sha, "dirty": bool}`` of the checkout holding this package, or None outside git."""
    def git(*args):
        return subprocess.run(["git", "-C", str(path), *args], capture_output=True, text=True, timeout=10)
    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return None
        status = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip())}


def controller_files(directory: Path = _DATA) -> dict[str, dict]:
    """``{name: {"file", "sha256", "bytes"}}`` for every stored controller ``<name>.npz``."""
    out = {}
    for p in sorted(Path(directory).glob("*.npz")):
        data = p.read_bytes()
        out[p.stem] = {"file": f"shuttle/data/{p.name}", "sha256": hashlib.sha256(data).hexdigest(),
                       "bytes": len(data)}
    return out


def provenance() -> dict:
    """The whole record: Python, platform, BLAS, package versions, git revision, controller file hashes."""
    return {"python": platform.python_version(), "platform": platform.platform(), "machine": platform.machine(),
            "blas": blas_info(), "packages": package_versions(), "git": git_revision(),
            "controllers": controller_files()}


def describe(p: dict) -> list[str]:
    """Human-readable lines for a :func:`provenance` record."""
    git = p.get("git")
    rev = "not a git checkout" if not git else f"{git['commit'][:12]}{' (uncommitted changes)' if git['dirty'] else ''}"
    lines = [f"Python {p['python']} on {p['platform']}; BLAS {p['blas']}; git revision {rev}",
             "packages: " + ", ".join(f"{k} {v}" for k, v in p["packages"].items())]
    lines += [f"{name}: {c['file']} sha256 {c['sha256']}"
              for name, c in p["controllers"].items()]
    return lines


if __name__ == "__main__":
    print("\n".join(describe(provenance())))
