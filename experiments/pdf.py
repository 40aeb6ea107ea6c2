"""The report's PDF and its size: compile ``report.tex`` with LaTeX and read what the log and ``.aux`` say.

:func:`build_pdf` runs ``latexmk`` (if on PATH) or ``pdflatex`` (twice, a third time when the log asks for
a rerun) in the directory of the ``.tex`` file and returns a :class:`PdfBuild`: whether the PDF was written,
its page count, the page on which the body ends (the LaTeX label ``body-end``, set just before the
References), every overfull box and every LaTeX error. It never raises on a LaTeX failure: the outcome is
in :attr:`PdfBuild.status`. :func:`body_words` counts the words of the report's body in its markdown form.
Without TeX, :data:`INSTALL_HINT` says what to install and how to build only the PDF afterwards.

The report's limits (GitHub issue 19): at most :data:`MAX_BODY_PAGES` pages and :data:`MAX_BODY_WORDS`
words of body (before the references and any appendix), no overfull boxes.
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["MAX_BODY_PAGES", "MAX_BODY_WORDS", "BODY_END_LABEL", "DEBIAN_PACKAGES", "INSTALL_HINT",
           "STATUS_BUILT", "STATUS_LATEX_ERROR", "STATUS_NO_TEX", "STATUSES", "PdfBuild", "strict_problems",
           "tex_engine", "build_pdf", "pdf_pages", "overfull_boxes", "log_errors", "label_page",
           "references_page", "body_end_page", "body_markdown", "body_words"]

logger = logging.getLogger(__name__)

MAX_BODY_PAGES = 15
MAX_BODY_WORDS = 6000
BODY_END_LABEL = "body-end"

DEBIAN_PACKAGES = ("texlive-latex-base", "texlive-latex-recommended", "texlive-latex-extra", "lmodern")
INSTALL_HINT = (
    "report.pdf needs LaTeX (pdflatex or latexmk), which is not on PATH. On Debian/Ubuntu install it with\n"
    f"    sudo apt-get install {' '.join(DEBIAN_PACKAGES)}\n"
    "and then build only the PDF from the results already computed (no new study) with\n"
    "    python -m experiments.compare --report-only --out results\n"
    "(report.md and report.tex are written either way; report.tex is self-contained).")

STATUS_BUILT = "built"              # the PDF was written (it may still have overfull boxes: see `overfull`)
STATUS_LATEX_ERROR = "latex-error"  # LaTeX stopped on an error (or timed out, or wrote no PDF)
STATUS_NO_TEX = "no-tex"            # neither latexmk nor pdflatex is on PATH
STATUSES = (STATUS_BUILT, STATUS_LATEX_ERROR, STATUS_NO_TEX)

# TeX wraps its log at 79 characters by default; a wide log keeps each message on one line.
_TEX_ENV = {"max_print_line": "10000", "error_line": "254", "half_error_line": "238"}
_ERROR_CONTEXT = 6  # lines kept after a "!" line (up to the "l.<line>" line that locates the error)


@dataclass(frozen=True)
class PdfBuild:
    """The outcome of one :func:`build_pdf` call.

    ``status`` is one of :data:`STATUSES`; ``built`` is true when the PDF was written. ``engine``:
    ``"latexmk"``, ``"pdflatex"`` or None (no TeX). ``pages``: the PDF's page count; ``body_pages``: the page
    on which the body ends (label ``body-end``; if the document has no such label, the page where the
    References section starts, and ``body_pages_from`` says which, or None when neither is known).
    ``overfull``: every "Overfull \\hbox"/"\\vbox" message of the log with its line information and the
    beginning of the offending text; ``errors``: each LaTeX error ("!" line and its context). ``log``: the
    ``.log`` file, ``pdf``: the PDF (None unless built), ``runs``: LaTeX passes (latexmk counts as one),
    ``seconds``: wall time, ``message``: one line for the user (the install hint when there is no TeX).
    """

    status: str
    built: bool
    engine: str | None
    pages: int | None
    body_pages: int | None
    body_pages_from: str | None
    overfull: tuple[str, ...]
    errors: tuple[str, ...]
    log: Path | None
    pdf: Path | None
    runs: int
    seconds: float
    message: str

    @property
    def clean(self) -> bool:
        """Built with no LaTeX error and no overfull box (what ``--strict-latex`` requires)."""
        return self.built and not self.errors and not self.overfull

    def problems(self) -> list[str]:
        """Why the build is not clean (empty when it is): :func:`strict_problems` of :meth:`summary`."""
        return strict_problems(self.summary())

    def summary(self) -> dict:
        """The build as a plain, JSON-serialisable dict (stored in summary.json's ``run.pdf``)."""
        return {"status": self.status, "built": self.built, "engine": self.engine, "pages": self.pages,
                "body_pages": self.body_pages, "body_pages_from": self.body_pages_from,
                "overfull": list(self.overfull), "errors": list(self.errors),
                "log": self.log.name if self.log else None, "pdf": self.pdf.name if self.pdf else None,
                "runs": self.runs, "seconds": round(self.seconds, 2), "message": self.message}


def strict_problems(build: dict | None) -> list[str]:
    """What ``--strict-latex`` rejects in a build summary (:meth:`PdfBuild.summary`, as stored in
    summary.json's ``run.pdf``): no PDF (a LaTeX error, or no TeX to check with), each LaTeX error and each
    overfull box. Empty when the build is clean."""
    if not build:
        return ["no PDF build recorded"]
    out = [] if build.get("built") else [f"report.pdf not built ({build.get('status')}): {build.get('message')}"]
    return out + [f"LaTeX error: {e}" for e in build.get("errors", ())] + list(build.get("overfull", ()))


def tex_engine() -> str | None:
    """``"latexmk"`` if it and pdflatex are on PATH, else ``"pdflatex"`` if that is, else None."""
    if shutil.which("pdflatex") is None:
        return None  # latexmk -pdf runs pdflatex: without it latexmk cannot build either
    return "latexmk" if shutil.which("latexmk") else "pdflatex"


def build_pdf(tex: Path, *, timeout: float = 300) -> PdfBuild:
    """Compile ``tex`` to PDF in its own directory and report the outcome (never raises on LaTeX failures).

    ``tex``: the ``.tex`` file (the PDF, ``.log`` and ``.aux`` land next to it; a PDF left from an earlier
    build is removed first, so a failure never leaves a stale PDF behind). ``timeout``: seconds allowed for
    each LaTeX pass (latexmk: for the whole build); a pass that exceeds it counts as a LaTeX error.

    Runs ``latexmk -pdf -interaction=nonstopmode -halt-on-error`` when latexmk is on PATH, otherwise
    ``pdflatex -interaction=nonstopmode -halt-on-error`` twice (labels and page references resolve on the
    second pass) and a third time if the log still says "Rerun to get ...". Then reads the page count from
    the log, ``body_pages`` from the ``.aux`` file and the overfull boxes and errors from the log.
    """
    tex = Path(tex).resolve()
    log_path, aux_path = tex.with_suffix(".log"), tex.with_suffix(".aux")
    pdf_path = tex.with_suffix(".pdf")
    t0 = time.perf_counter()
    engine = tex_engine()
    if engine is None:
        logger.info("no pdflatex on PATH: %s not built", pdf_path.name)
        return PdfBuild(STATUS_NO_TEX, False, None, None, None, None, (), (), None, None, 0,
                        time.perf_counter() - t0, INSTALL_HINT)
    pdf_path.unlink(missing_ok=True)
    env = {**os.environ, **_TEX_ENV}
    if engine == "latexmk":
        commands = [["latexmk", "-pdf", "-interaction=nonstopmode", "-halt-on-error", tex.name]]
    else:
        commands = [["pdflatex", "-interaction=nonstopmode", "-halt-on-error", tex.name]] * 2
    runs, failure = 0, None
    while commands:
        cmd = commands.pop(0)
        runs += 1
        logger.info("LaTeX pass %d: %s (in %s)", runs, " ".join(cmd), tex.parent)
        try:
            pr = subprocess.run(cmd, cwd=tex.parent, env=env, capture_output=True, text=True,
                                errors="replace", timeout=timeout, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            failure = f"{cmd[0]} timed out after {timeout:g} s (pass {runs})"
            break
        except OSError as e:  # vanished from PATH, not executable, ...
            failure = f"{cmd[0]} could not run: {e}"
            break
        if pr.returncode != 0:
            failure = f"{cmd[0]} exited with status {pr.returncode} (pass {runs})"
            break
        if engine == "pdflatex" and not commands and runs < 3 and _needs_rerun(_read(log_path)):
            commands.append(cmd)
    log_text = _read(log_path)
    errors = tuple(log_errors(log_text))
    if failure is None and not pdf_path.is_file():
        failure = f"{engine} finished but wrote no {pdf_path.name}"
    if failure is not None and not errors:
        errors = (failure,)
    overfull = tuple(overfull_boxes(log_text))
    seconds = time.perf_counter() - t0
    logp = log_path if log_path.is_file() else None
    if failure is not None:
        pdf_path.unlink(missing_ok=True)  # a PDF written before the error is incomplete
        message = f"{failure}; {len(errors)} LaTeX error(s), see {log_path}"
        logger.info("%s", message)
        return PdfBuild(STATUS_LATEX_ERROR, False, engine, None, None, None, overfull, errors, logp, None, runs,
                        seconds, message)
    pages = pdf_pages(log_text)
    body, body_from = body_end_page(_read(aux_path))
    message = (f"wrote {pdf_path.name} ({pages} pages"
               + (f", body {body} pages" if body is not None else ", body end unknown") + ")"
               + (f", {len(overfull)} overfull box(es)" if overfull else ""))
    logger.info("%s in %.1f s, %d pass(es) of %s", message, seconds, runs, engine)
    return PdfBuild(STATUS_BUILT, True, engine, pages, body, body_from, overfull, errors, logp, pdf_path, runs,
                    seconds, message)


# --------------------------------------------------------------------------------------------------
# reading the log and the aux file

def _read(path: Path) -> str:
    try:
        return Path(path).read_text(errors="replace")
    except OSError:
        return ""


def _needs_rerun(log_text: str) -> bool:
    """True when the log asks for another pass (LaTeX's labels, hyperref's outlines, rerunfilecheck)."""
    return re.search(r"Rerun to get|Please rerun LaTeX|Label\(s\) may have changed", log_text) is not None


def pdf_pages(log_text: str) -> int | None:
    """The page count from the log's "Output written on X.pdf (N pages, ...)" line (None if absent)."""
    m = re.findall(r"Output written on .*?\((\d+) pages?", log_text, re.S)
    return int(m[-1]) if m else None


def overfull_boxes(log_text: str) -> list[str]:
    """Every "Overfull \\hbox"/"\\vbox" message of ``log_text`` with its line information and, when the log
    shows it, the start of the offending text (font switches stripped)."""
    out = []
    lines = log_text.splitlines()
    for i, line in enumerate(lines):
        if not re.match(r"Overfull \\[hv]box", line):
            continue
        context = ""
        if i + 1 < len(lines):
            context = re.sub(r"\\[A-Za-z0-9]+/[^ ]*/[^ ]*/[^ ]*/[0-9.]+ ?", "", lines[i + 1])  # \T1/cmr/m/n/10
            context = re.sub(r"(\[\])+", " ", context).strip()
        out.append(line.strip() + (f": {context[:120]}" if context else ""))
    return out


def log_errors(log_text: str) -> list[str]:
    """Each LaTeX error of ``log_text``: the line starting with "!" and the lines after it up to the
    "l.<number>" line that says where (at most a few lines), joined with " | "."""
    out = []
    lines = log_text.splitlines()
    for i, line in enumerate(lines):
        if not line.startswith("!"):
            continue
        chunk = [line.strip()]
        for follow in lines[i + 1:i + 1 + _ERROR_CONTEXT]:
            if follow.startswith("!") or not follow.strip():
                break
            chunk.append(follow.strip())
            if re.match(r"l\.\d+", follow):
                break
        out.append(" | ".join(chunk))
    return out


def _group(text: str, i: int) -> tuple[str, int] | None:
    """The balanced ``{...}`` group starting at ``text[i]`` and the index after it (None if none there)."""
    if i >= len(text) or text[i] != "{":
        return None
    depth = 0
    for j in range(i, len(text)):
        if text[j] == "{":
            depth += 1
        elif text[j] == "}":
            depth -= 1
            if depth == 0:
                return text[i + 1:j], j + 1
    return None


def label_page(aux_text: str, label: str) -> int | None:
    """The page of ``\\label{label}`` from an ``.aux`` file's ``\\newlabel{label}{{number}{page}...}``
    (hyperref adds more groups after the page), or None when absent or not an arabic number."""
    key = "\\newlabel{" + label + "}"
    at = aux_text.rfind(key)
    if at < 0:
        return None
    outer = _group(aux_text, at + len(key))
    if outer is None:
        return None
    first = _group(outer[0], 0)
    second = _group(outer[0], first[1]) if first else None
    page = second[0].strip() if second else ""
    return int(page) if page.isdigit() else None


def references_page(aux_text: str) -> int | None:
    """The page on which the References section starts, from its table-of-contents line in the ``.aux``
    file (``\\contentsline {section}{...References}{page}...``), or None."""
    m = re.findall(r"\\contentsline \{section\}\{(?:\\numberline \{[^{}]*\})?\s*[^{}]*?References\}\{(\d+)\}",
                   aux_text)
    return int(m[-1]) if m else None


def body_end_page(aux_text: str) -> tuple[int | None, str | None]:
    """``(page, source)``: the page of the label ``body-end`` (source ``"label"``), else the page where the
    References section starts (``"references"``), else ``(None, None)``."""
    page = label_page(aux_text, BODY_END_LABEL)
    if page is not None:
        return page, "label"
    page = references_page(aux_text)
    return (page, "references") if page is not None else (None, None)


# --------------------------------------------------------------------------------------------------
# the body's size in words

_BODY_END_HEADING = re.compile(r"^#{1,6}\s+(?:[0-9A-Z]{1,3}[.)]\s*)*(References|Bibliography|Appendix)\b",
                               re.M | re.I)


def body_markdown(markdown: str) -> str:
    """The body of the report: everything before the first heading named References, Bibliography or
    Appendix (numbered or not, any level); the whole text if there is none."""
    m = _BODY_END_HEADING.search(markdown)
    return markdown[:m.start()] if m else markdown


def body_words(markdown: str) -> int:
    """The number of words in the body of a markdown report (:func:`body_markdown`).

    A word is a whitespace-separated token with at least one letter or digit, counted after removing
    markdown syntax that is not text: link and image targets (``](path)``), HTML comments, table rules
    (``|---|``) and pipes. Headings, captions, table cells, numbers and formulas count as words.
    """
    text = body_markdown(markdown)
    text = re.sub(r"<!--.*?-->", " ", text, flags=re.S)
    text = re.sub(r"\]\([^)]*\)", "] ", text)
    text = text.replace("|", " ")
    return sum(1 for tok in text.split() if re.search(r"\w", tok))
