"""The study's controllers: design, storage with provenance, and loading.

Every controller maps the 5 signals ``[φ_cmd, p, r, n_y, φ]`` (olic outputs 19–23) to the 2 commands
``[u_ele, u_rud]`` (olic inputs 16–17), so ``closed_loop(olic(case), K)`` works for any stored K.

``k_h`` is the guide's H∞ controller: synthesis on ``olic`` without the uncertainty channels
(``sel(olic, 10:23, 10:17)``: 9 errors + 5 measurements × 6 exogenous signals + 2 controls) by a γ
bisection in [0, 5] with tolerance 0.1 (``hinfsyn(olic_h, 5, 2, 0, 5, 0.1)``); it ignores the aero
uncertainty entirely. ``k_x`` and ``k_mu_complex`` (complex D-K iteration) and ``k_mu`` (mixed μ-synthesis
from ``k_mu_complex``, :func:`shuttle.designs.design_k_mu_mixed`) use the same :func:`save_controller` /
:data:`DESIGNERS` mechanism. ``k_mu_complex.npz`` is byte for byte the complex D-K controller that was stored
as ``k_mu`` before the mixed design (its ``meta["name"]`` still says ``k_mu``; SHA-256 pinned in
tests/test_shuttle.py).

Stored form: ``shuttle/data/<name>.npz`` with arrays ``A, B, C, D`` and ``meta``, a JSON string (how it was
made, γ, case, date, library versions, channel names). Regenerate with::

    python -m shuttle.controllers --regenerate k_h
    python -m shuttle.controllers --regenerate k_mu_complex   # complex D-K (minutes: docs/decisions/0009)
    python -m shuttle.controllers --regenerate k_mu           # mixed, from the stored k_mu_complex
"""

from __future__ import annotations

import argparse
import logging
import datetime as _dt
import json
import platform
import re
import sys
from collections.abc import Callable
from pathlib import Path

import control
import numpy as np

from mubounds.synthesis.hinf import HinfResult, hinfsyn_bisect

from .actuators import ActuatorCase, get_case
from .interconnection import CONTROLS, MEASUREMENTS, NCON, NMEAS, hinf_plant
from .provenance import blas_info, package_versions

__all__ = ["DATA_DIR", "ControllerNotFoundError", "design_k_h", "available_controllers", "library_versions",
           "save_controller", "controller_metadata", "load_controller", "make_k_h", "make_k_mu",
           "make_k_mu_complex", "make_k_x", "DESIGNERS", "regenerate", "main"]

DATA_DIR = Path(__file__).resolve().parent / "data"
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class ControllerNotFoundError(FileNotFoundError):
    """The requested controller has no stored file (not designed yet, or a typo)."""


def design_k_h(case: "str | ActuatorCase" = "original", *, gmin: float = 0.0, gmax: float = 5.0,
               tol: float = 0.1, omega=None, plant: control.StateSpace | None = None) -> HinfResult:
    """H∞ design of ``k_h`` on ``olic_h = sel(olic(case), 10:23, 10:17)`` (nmeas = 5, ncon = 2).

    ``plant`` replaces ``olic_h`` (same channels), e.g. a copy perturbed at the rounding level to see how far
    another LAPACK build would move k_h. Returns the :class:`~mubounds.synthesis.hinf.HinfResult` (``.controller`` is
    K, ``.gamma`` the smallest verified γ, at most ``tol`` above a rejected one).
    """
    case = get_case(case)
    plant = hinf_plant(case) if plant is None else plant
    res = hinfsyn_bisect(plant, NMEAS, NCON, gmin=gmin, gmax=gmax, tol=tol, omega=omega)
    K = res.controller
    K = control.ss(K.A, K.B, K.C, K.D, inputs=list(MEASUREMENTS), outputs=list(CONTROLS),
                   states=list(K.state_labels), name="k_h")
    return HinfResult(controller=K, gamma=res.gamma, gamma_lower=res.gamma_lower, peak=res.peak,
                      peak_frequency=res.peak_frequency, poles=res.poles, log=res.log, tol=res.tol)


# --------------------------------------------------------------------------------------------------
# storage

def _path(name: str, directory: Path | None) -> Path:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"controller name must be an identifier like 'k_h', got {name!r}")
    return Path(directory or DATA_DIR) / f"{name}.npz"


def available_controllers(directory: Path | None = None) -> list[str]:
    """Names of the stored controllers (files ``<name>.npz`` in the data directory)."""
    d = Path(directory or DATA_DIR)
    return sorted(p.stem for p in d.glob("*.npz")) if d.is_dir() else []


def library_versions() -> dict[str, str]:
    """Versions of everything that influences a synthesised controller's numbers."""
    return {"python": platform.python_version(), "blas": blas_info(),
            **package_versions(("numpy", "scipy", "control", "slycot", "mubounds"))}


def save_controller(name: str, K: control.StateSpace, meta: dict, *, directory: Path | None = None) -> Path:
    """Write ``K`` (A, B, C, D) and ``meta`` (JSON-serialisable dict) to ``<directory>/<name>.npz``.

    The channel names, the order and the save date are added to ``meta`` so a file explains itself.
    """
    path = _path(name, directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(meta)
    meta.setdefault("name", name)
    meta.setdefault("saved", _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
    meta.setdefault("versions", library_versions())
    meta["inputs"] = list(K.input_labels)
    meta["outputs"] = list(K.output_labels)
    meta["order"] = int(K.nstates)
    text = json.dumps(meta, indent=1, sort_keys=True, default=_json_default)
    np.savez(path, A=np.asarray(K.A, float), B=np.asarray(K.B, float), C=np.asarray(K.C, float),
             D=np.asarray(K.D, float), meta=np.array(text))
    return path


def controller_metadata(name: str, *, directory: Path | None = None) -> dict:
    """The provenance dict stored with controller ``name``."""
    with _open(name, directory) as data:
        return json.loads(str(data["meta"]))


def load_controller(name: str, *, directory: Path | None = None) -> control.StateSpace:
    """Stored controller ``name`` (e.g. ``"k_h"``) as a ``control.StateSpace`` with its channel names."""
    with _open(name, directory) as data:
        meta = json.loads(str(data["meta"]))
        a, b, c, d = (np.array(data[k], float) for k in "ABCD")
    n = a.shape[0]
    return control.ss(a, b.reshape(n, -1), c.reshape(-1, n), d, inputs=meta.get("inputs"),
                      outputs=meta.get("outputs"), states=[f"k{i}" for i in range(n)], name=name)


def _open(name, directory):
    path = _path(name, directory)
    if not path.is_file():
        have = available_controllers(directory)
        hint = (f"run `python -m shuttle.controllers --regenerate {name}`" if name in DESIGNERS else
                "k_x and k_mu come from the D-K design and are not designed yet" if name in ("k_x", "k_mu")
                else "no designer is registered under that name")
        raise ControllerNotFoundError(
            f"controller {name!r} not found ({path}); {hint}. Stored: {', '.join(have) or 'none'}")
    return np.load(path, allow_pickle=False)


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


# --------------------------------------------------------------------------------------------------
# regeneration

def make_k_h(case: "str | ActuatorCase" = "original") -> tuple[control.StateSpace, dict]:
    """Design ``k_h`` and its provenance record (used by ``--regenerate k_h``)."""
    case = get_case(case)
    res = design_k_h(case)
    meta = {
        "description": "H-infinity controller k_h: no model uncertainty in the design",
        "method": ("mubounds.synthesis.hinf.hinfsyn_bisect(olic_h, nmeas=5, ncon=2, gmin=0, gmax=5, tol=0.1) "
                   "with slycot.sb10fd; olic_h = olic(case) outputs 10-23 x inputs 10-17 (1-based), "
                   "the guide's hinfsyn(sel(olic,10:23,10:17),5,2,0,5,0.1)"),
        "command": f"python -m shuttle.controllers --regenerate k_h --case {case.name}",
        "case": case.describe(),
        "gamma": res.gamma,
        "gamma_lower": res.gamma_lower,
        "peak": res.peak,
        "peak_frequency": res.peak_frequency,
        "closed_loop_max_pole_real": float(np.max(res.poles.real)),
        "bisection": [[s.gamma, s.accepted, s.reason] for s in res.log],
    }
    return res.controller, meta


def make_k_mu(case: "str | ActuatorCase" = "original") -> tuple[control.StateSpace, dict]:
    """Design ``k_mu`` (mixed μ-synthesis by trust-region minimax from ``k_mu_complex``,
    :func:`shuttle.designs.design_k_mu_mixed`) with provenance."""
    from .designs import make_k_mu_mixed as _make
    return _make(case)


def make_k_mu_complex(case: "str | ActuatorCase" = "original") -> tuple[control.StateSpace, dict]:
    """Design ``k_mu_complex`` (complex D-K iteration, :func:`shuttle.designs.design_k_mu`) with provenance."""
    from .designs import make_k_mu_complex as _make
    return _make(case)


def make_k_x(case: "str | ActuatorCase" = "original") -> tuple[control.StateSpace, dict]:
    """Design ``k_x`` (D-K for a reduced uncertainty level, :func:`shuttle.designs.design_k_x`)."""
    from .designs import make_k_x as _make
    return _make(case)


#: name → function returning (controller, metadata). The D-K work registers k_x and k_mu here.
DESIGNERS: dict[str, Callable[..., tuple[control.StateSpace, dict]]] = {
    "k_h": make_k_h, "k_mu": make_k_mu, "k_mu_complex": make_k_mu_complex, "k_x": make_k_x}


def regenerate(name: str, case: "str | ActuatorCase" = "original", *, directory: Path | None = None) -> Path:
    """Re-design controller ``name`` on ``case`` and store it; returns the file written."""
    if name not in DESIGNERS:
        later = " (k_x and k_mu are added by the D-K design work)" if name in ("k_x", "k_mu") else ""
        raise ValueError(f"no designer for {name!r}{later}; registered: {', '.join(DESIGNERS)}")
    K, meta = DESIGNERS[name](case)
    return save_controller(name, K, meta, directory=directory)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m shuttle.controllers", description=__doc__.split("\n")[0])
    parser.add_argument("--regenerate", metavar="NAME", action="append", default=[],
                        help=f"re-design and store a controller (registered: {', '.join(DESIGNERS)})")
    parser.add_argument("--case", default="original", help="actuator case to design on (default: original)")
    parser.add_argument("--list", action="store_true", help="list stored controllers with their gamma")
    args = parser.parse_args(argv)
    if args.regenerate:   # the designs report their stages through logging
        logging.basicConfig(level=logging.INFO, format="%(relativeCreated)8.0f %(message)s")
    if not args.regenerate and not args.list:
        parser.print_help()
        return 0
    for name in args.regenerate:
        try:
            path = regenerate(name, args.case)
        except (ValueError, TypeError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        meta = controller_metadata(name, directory=path.parent)
        figures = [f"{label} {meta[key]:.6g}" for key, label in
                   (("gamma", "gamma"), ("peak", "peak"), ("certified_RP_upper", "certified RP upper"),
                    ("certified_RP_lower", "lower")) if isinstance(meta.get(key), (int, float))]
        print(f"wrote {path}: order {meta['order']}" + "".join(", " + f for f in figures))
    if args.list:
        for name in available_controllers():
            meta = controller_metadata(name)
            print(f"{name}: order {meta.get('order')}, gamma {meta.get('gamma')}, case "
                  f"{meta.get('case', {}).get('name')}, saved {meta.get('saved')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
