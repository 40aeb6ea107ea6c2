"""The report and its PDF, rebuilt from stored study results without running the study.

``tests/data/study_results.tar.xz`` is a complete study output (``python -m experiments.fixture RESULTS_DIR
tests/data/study_results.tar.xz`` regenerates it after a study); ``--report-only`` rebuilds summary, figures,
report.md/.tex and, when pdflatex is on PATH, report.pdf from it (about 10–15 s). The report's limits (GitHub
issue 19): body ≤ 6000 words and ≤ 15 PDF pages, no LaTeX error, no overfull box. Without TeX the PDF checks
are skipped (CI installs TeX Live, see .ci/run). The build_pdf helpers are also tested on tiny documents.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest

import experiments.compare as compare
from experiments import pdf
from experiments.fixture import make_fixture, placeholder_png, png_size, unpack_fixture

FIXTURE = Path(__file__).resolve().parent / "data" / "study_results.tar.xz"
HAVE_TEX = pdf.tex_engine() is not None
needs_tex = pytest.mark.skipif(not HAVE_TEX, reason="pdflatex not on PATH: PDF checks skipped (" +
                               "sudo apt-get install " + " ".join(pdf.DEBIAN_PACKAGES) + ")")
MAX_TOTAL_PAGES = 30  # body ≤ 15 pages plus references and appendices


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The fixture's results unpacked and the report rebuilt: ``(out, rc, markdown, run.pdf summary)``."""
    out = unpack_fixture(FIXTURE, tmp_path_factory.mktemp("fixture") / "results")
    rc = compare.main(["--report-only", "--out", str(out)])
    md = (out / "report.md").read_text() if (out / "report.md").is_file() else ""
    build = json.loads((out / "summary.json").read_text())["run"].get("pdf")
    return out, rc, md, build


@pytest.mark.slow
def test_report_rebuilds_from_the_fixture(report):
    out, rc, md, build = report
    assert rc == 0
    for name in ("report.md", "report.tex", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 1000, name
    body = pdf.body_markdown(md)
    assert body != md, "report.md has no References (or Appendix) heading: the body's end is unknown"
    assert 500 < pdf.body_words(md) == build["body_words"]
    assert build["status"] in pdf.STATUSES


@pytest.mark.slow
@needs_tex
def test_report_pdf_builds_without_latex_errors(report):
    out, _, _, build = report
    assert build["status"] == pdf.STATUS_BUILT, build["message"]
    assert build["errors"] == []
    assert (out / "report.pdf").is_file()
    assert build["pages"] is not None and 1 <= build["pages"] <= MAX_TOTAL_PAGES + 10
    assert build["body_pages"] is not None and build["body_pages"] <= build["pages"]


@pytest.mark.slow
def test_report_size_limits(report):
    """The limits of issue 19: ≤ 6000 body words; with TeX ≤ 15 body pages (label body-end), ≤ 30 pages in all,
    no overfull box (what ``--strict-latex`` checks)."""
    _, _, md, build = report
    problems = []
    words = pdf.body_words(md)
    if words > pdf.MAX_BODY_WORDS:
        problems.append(f"body has {words} words > {pdf.MAX_BODY_WORDS}")
    if HAVE_TEX:
        if build.get("body_pages_from") != "label":
            problems.append(f"no \\label{{{pdf.BODY_END_LABEL}}} before the References "
                            f"(body end taken from: {build.get('body_pages_from')})")
        if build.get("body_pages") is None or build["body_pages"] > pdf.MAX_BODY_PAGES:
            problems.append(f"body ends on page {build.get('body_pages')} > {pdf.MAX_BODY_PAGES}")
        if build.get("pages") is None or build["pages"] > MAX_TOTAL_PAGES:
            problems.append(f"{build.get('pages')} pages > {MAX_TOTAL_PAGES}")
        problems += pdf.strict_problems(build)
    assert not problems, "\n".join(problems)


# --------------------------------------------------------------------------------------------------
# build_pdf on tiny documents

def _doc(body: str) -> str:
    return "\\documentclass{article}\n\\usepackage[hidelinks]{hyperref}\n\\begin{document}\n" + body + "\n\\end{document}\n"


@needs_tex
def test_build_pdf_clean_document_reads_pages_and_body_end(tmp_path):
    tex = tmp_path / "doc.tex"
    tex.write_text(_doc("\\section{Body}Text.\\newpage More.\\label{body-end}\\newpage\\section{References}R."))
    b = pdf.build_pdf(tex)
    assert b.status == pdf.STATUS_BUILT and b.built and b.clean and b.problems() == []
    assert b.engine in ("pdflatex", "latexmk") and b.runs >= 1
    assert (b.pages, b.body_pages, b.body_pages_from) == (3, 2, "label")
    assert b.pdf == tex.with_suffix(".pdf") and b.pdf.is_file() and b.log.is_file()
    assert "3 pages, body 2 pages" in b.message
    assert json.loads(json.dumps(b.summary()))["pages"] == 3


@needs_tex
def test_build_pdf_reports_overfull_boxes_and_falls_back_to_references(tmp_path):
    tex = tmp_path / "wide.tex"
    tex.write_text(_doc("\\section{Body}\\noindent\\hbox to 1.5\\textwidth{wide}\n\n\\section{References}R."))
    b = pdf.build_pdf(tex)
    assert b.status == pdf.STATUS_BUILT and not b.clean
    assert len(b.overfull) == 1 and b.overfull[0].startswith("Overfull \\hbox") and "lines" in b.overfull[0]
    assert (b.body_pages, b.body_pages_from) == (1, "references")
    assert pdf.strict_problems(b.summary()) == list(b.overfull)


@needs_tex
def test_build_pdf_latex_error_is_a_status_not_an_exception(tmp_path):
    tex = tmp_path / "bad.tex"
    tex.write_text(_doc("Fine.\n\\undefinedmacro\n"))
    tex.with_suffix(".pdf").write_bytes(b"stale")
    b = pdf.build_pdf(tex, timeout=120)
    assert b.status == pdf.STATUS_LATEX_ERROR and not b.built and b.pdf is None
    assert not tex.with_suffix(".pdf").exists()  # no stale or partial PDF left behind
    assert any("Undefined control sequence" in e and "l.5" in e for e in b.errors), b.errors
    assert pdf.strict_problems(b.summary())[0].startswith("report.pdf not built (latex-error)")


def test_build_pdf_without_tex_gives_the_install_hint(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    tex = tmp_path / "doc.tex"
    tex.write_text(_doc("x"))
    b = pdf.build_pdf(tex)
    assert (b.status, b.built, b.engine, b.pages) == (pdf.STATUS_NO_TEX, False, None, None)
    assert b.message == pdf.INSTALL_HINT
    assert "sudo apt-get install texlive-latex-base texlive-latex-recommended texlive-latex-extra" in b.message
    assert "python -m experiments.compare --report-only --out results" in b.message


def test_strict_latex_flag_sets_the_exit_status(tmp_path, monkeypatch):
    builds = {"clean": {"status": "built", "built": True, "errors": [], "overfull": []},
              "overfull": {"status": "built", "built": True, "errors": [], "overfull": ["Overfull \\hbox (2pt too wide)"]},
              "error": {"status": "latex-error", "built": False, "errors": ["! Undefined control sequence."],
                        "overfull": [], "message": "pdflatex exited with status 1"}}
    for kind, build in builds.items():
        monkeypatch.setattr(compare, "finish", lambda *a, build=build, **k: {"run": {"pdf": build}})
        args = ["--report-only", "--out", str(tmp_path)]
        assert compare.main(args) == 0, kind
        assert compare.main(args + ["--strict-latex"]) == (0 if kind == "clean" else 1), kind


# --------------------------------------------------------------------------------------------------
# log and aux parsing, word count

def test_label_and_page_parsing():
    aux = ("\\newlabel{x}{{1}{1}{}{section.1}{}}\n\\newlabel{body-end}{{4}{12}{References}{section*.4}{}}\n"
           "\\@writefile{toc}{\\contentsline {section}{\\numberline {5}References}{13}{section.5}}\n")
    assert pdf.label_page(aux, "body-end") == 12
    assert pdf.label_page("\\newlabel{body-end}{{}{7}}", "body-end") == 7  # without hyperref
    assert pdf.label_page(aux, "missing") is None
    assert pdf.references_page(aux) == 13
    assert pdf.body_end_page(aux) == (12, "label")
    assert pdf.body_end_page("") == (None, None)
    assert pdf.pdf_pages("Output written on report.pdf (27 pages, 4700872 bytes).") == 27
    assert pdf.pdf_pages("No pages of output.") is None
    log = ("Overfull \\hbox (16.7pt too wide) in paragraph at lines 453--454\n"
           "[]\\T1/cmr/m/n/10 Re-synthesising k_h\n []\n\n! Missing $ inserted.\n<inserted text>\n$\nl.42 a_b\n\n")
    assert pdf.overfull_boxes(log) == ["Overfull \\hbox (16.7pt too wide) in paragraph at lines 453--454: "
                                       "Re-synthesising k_h"]
    assert pdf.log_errors(log) == ["! Missing $ inserted. | <inserted text> | $ | l.42 a_b"]


def test_body_words_stops_at_the_references():
    md = ("# Title\n\nOne two three.\n\n| a | b |\n|---|---|\n| 1.5 | x → y |\n\n![A caption](original/np.png)\n\n"
          "## 5. References\n\nmany words here\n\n## Appendix: more\n\nmore words")
    # Title, One, two, three., a, b, 1.5, x, y, ![A, caption]
    assert pdf.body_words(md) == 11
    assert pdf.body_words("## Appendix\n\nx y") == 0
    assert pdf.body_words("no headings at all") == 4


def test_fixture_round_trip(tmp_path):
    res = tmp_path / "results"
    (res / "original").mkdir(parents=True)
    (res / "summary.json").write_text(json.dumps({"cases": {}, "provenance": {"git": {"commit": "abc"}}}))
    step = {"controllers": {"k_h": {"nominal": {"metrics": {"overshoot_pct": 1.234567890123456},
                                                "series": {"t": [0.0, 0.02], "phi": [0.1234567890123456, None]}}}}}
    (res / "original" / "step.json").write_text(json.dumps(step))
    (res / "original" / "np.png").write_bytes(placeholder_png(30, 20))
    archive = make_fixture(res, tmp_path / "fx.tar.xz")
    dest = unpack_fixture(archive, tmp_path / "unpacked")
    got = json.loads((dest / "original" / "step.json").read_text())["controllers"]["k_h"]["nominal"]
    assert got["metrics"] == {"overshoot_pct": 1.234567890123456}       # metrics exactly
    assert got["series"]["phi"] == [0.123456789, None]                  # series to 10 digits
    assert png_size(dest / "original" / "np.png") == (30, 20)           # a placeholder of the same size
    assert json.loads((dest / "summary.json").read_text())["cases"] == {}
    assert not (dest / "fixture.json").exists()
    with pytest.raises(ValueError):
        make_fixture(res, tmp_path / "fx.zip")
    assert struct.unpack(">II", placeholder_png(7, 3)[16:24]) == (7, 3)
