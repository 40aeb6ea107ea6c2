"""A compact copy of a study's results, to rebuild the report in a test without running the study.

::

    python -m experiments.fixture RESULTS_DIR tests/data/study_results.tar.xz

packs ``RESULTS_DIR/summary.json`` and every per-case ``RESULTS_DIR/<case>/*.json`` (no figures) into a
``.tar.xz`` (or ``.tar.gz``, by the archive's suffix). Every number the report prints is kept exactly: the
JSON is rewritten compactly and only the sampled time series of ``step.json`` (which only the time-response
figures and the signal-difference percentages use) are rounded to :data:`SERIES_DIGITS` significant digits,
at every sample (the metrics are untouched). Instead of the per-case PNGs the archive records each one's
pixel size (``fixture.json``); :func:`unpack_fixture` writes a blank placeholder of that size for each, so
the report includes the same figures at the same size and the PDF has the page count of the real one.

Regenerate the test fixture after a study whose results change the report (new analyses, controllers,
figures): ``make study`` then the command above.
"""

from __future__ import annotations

import argparse
import io
import json
import logging
import struct
import sys
import tarfile
import time
import zlib
from pathlib import Path

__all__ = ["SERIES_DIGITS", "MANIFEST", "compact_step", "png_size", "placeholder_png", "make_fixture",
           "unpack_fixture", "main"]

logger = logging.getLogger(__name__)

SERIES_DIGITS = 10
MANIFEST = "fixture.json"
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _round(value, digits: int):
    if isinstance(value, float):
        return float(f"{value:.{digits}g}")
    if isinstance(value, list):
        return [_round(v, digits) for v in value]
    return value


def compact_step(data: dict, digits: int = SERIES_DIGITS) -> dict:
    """``step.json``'s content with every time series rounded to ``digits`` significant digits (all the
    samples and every other field, the metrics included, unchanged)."""
    out = dict(data)
    ctrls = {}
    for name, res in data.get("controllers", {}).items():
        res = dict(res)
        for label in ("nominal", "perturbed"):
            if isinstance(res.get(label), dict) and "series" in res[label]:
                res[label] = {**res[label], "series": {k: _round(v, digits) for k, v in res[label]["series"].items()}}
        ctrls[name] = res
    out["controllers"] = ctrls
    return out


def png_size(path: Path) -> tuple[int, int]:
    """``(width, height)`` in pixels from a PNG file's header."""
    head = Path(path).read_bytes()[:24]
    if head[:8] != _PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise ValueError(f"{path} is not a PNG file")
    return struct.unpack(">II", head[16:24])


def placeholder_png(width: int, height: int) -> bytes:
    """A blank light-grey 8-bit greyscale PNG of ``width`` × ``height`` pixels (a few kB)."""
    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    raw = (b"\x00" + b"\xf0" * width) * height
    return (_PNG_SIGNATURE + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def _add(tf: tarfile.TarFile, name: str, data: bytes) -> None:
    info = tarfile.TarInfo(name)
    info.size, info.mtime, info.mode = len(data), 0, 0o644
    tf.addfile(info, io.BytesIO(data))


def make_fixture(results: Path, archive: Path, *, digits: int = SERIES_DIGITS) -> Path:
    """Pack the study results in ``results`` into ``archive`` (``.tar.xz`` or ``.tar.gz``) and return it.

    ``results``: a study's output directory (``summary.json`` and ``<case>/<analysis>.json``; per-case PNGs
    are recorded by size only). ``archive``: the file to write. ``digits``: significant digits kept in the
    time series of ``step.json``.
    """
    results, archive = Path(results), Path(archive)
    summary = results / "summary.json"
    if not summary.is_file():
        raise FileNotFoundError(f"{summary} not found: not a study output directory")
    mode = {".xz": "w:xz", ".gz": "w:gz"}.get(archive.suffix)
    if mode is None or not archive.name.endswith((".tar.xz", ".tar.gz")):
        raise ValueError(f"{archive}: the archive must end in .tar.xz or .tar.gz")
    files = [summary] + sorted(p for p in results.glob("*/*.json"))
    figures = {str(p.relative_to(results)): list(png_size(p)) for p in sorted(results.glob("*/*.png"))}
    git = (json.loads(summary.read_text()).get("provenance") or {}).get("git") or {}
    manifest = {"study_commit": git.get("commit"), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "series_digits": digits, "files": [str(p.relative_to(results)) for p in files],
                "figures": figures}
    archive.parent.mkdir(parents=True, exist_ok=True)
    kw = {"preset": 9} if mode == "w:xz" else {"compresslevel": 9}
    with tarfile.open(archive, mode, **kw) as tf:
        _add(tf, MANIFEST, json.dumps(manifest, indent=1).encode())
        for p in files:
            data = json.loads(p.read_text())
            if p.name == "step.json":
                data = compact_step(data, digits)
            _add(tf, str(p.relative_to(results)), json.dumps(data, separators=(",", ":"), allow_nan=False).encode())
    logger.info("wrote %s (%d JSON files, %d figure sizes, %.0f kB)", archive, len(files), len(figures),
                archive.stat().st_size / 1e3)
    return archive


def unpack_fixture(archive: Path, dest: Path) -> Path:
    """Unpack ``archive`` (made by :func:`make_fixture`) into the directory ``dest`` and write a placeholder
    PNG of the recorded size for every per-case figure; returns ``dest``, ready for
    ``python -m experiments.compare --report-only --out dest``."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tarfile.open(archive) as tf:
        manifest = json.loads(tf.extractfile(MANIFEST).read())
        members = [m for m in tf.getmembers() if m.name != MANIFEST]
        tf.extractall(dest, members=members, filter="data")
    for rel, (w, h) in manifest.get("figures", {}).items():
        target = dest / rel
        if dest.resolve() not in target.resolve().parents:
            raise ValueError(f"{archive}: figure path {rel!r} leaves the directory")
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(placeholder_png(int(w), int(h)))
    return dest


def main(argv=None) -> int:
    """``python -m experiments.fixture RESULTS_DIR ARCHIVE``: :func:`make_fixture` from the command line."""
    p = argparse.ArgumentParser(prog="python -m experiments.fixture", description=__doc__.split("\n")[0])
    p.add_argument("results", type=Path, help="the study's output directory (e.g. results)")
    p.add_argument("archive", type=Path, help="the archive to write (.tar.xz or .tar.gz)")
    p.add_argument("--digits", type=int, default=SERIES_DIGITS, help="significant digits of the time series")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stdout)
    try:
        make_fixture(args.results, args.archive, digits=args.digits)
    except (FileNotFoundError, ValueError) as exc:  # not a study directory, or a malformed one
        p.error(str(exc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
