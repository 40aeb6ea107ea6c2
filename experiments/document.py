"""A tiny document model rendered both as Markdown and as self-contained LaTeX (the report).

Text is written once, in plain Unicode (μ, σ̄, α, ≤ …); :func:`tex_text` escapes it and turns the symbols
into LaTeX math, so both renderings carry the same words and numbers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

__all__ = ["tex_text", "TEXT_WIDTH_CHARS", "column_spec", "Doc"]

_SYMBOLS = [
    ("σ̄", r"$\bar\sigma$"), ("μ", r"$\mu$"), ("σ", r"$\sigma$"), ("Δ", r"$\Delta$"), ("δ", r"$\delta$"),
    ("α", r"$\alpha$"), ("γ", r"$\gamma$"), ("φ", r"$\phi$"), ("ω", r"$\omega$"), ("ζ", r"$\zeta$"),
    ("η", r"$\eta$"), ("β", r"$\beta$"), ("θ", r"$\theta$"), ("π", r"$\pi$"),
    ("≤", r"$\le$"), ("≥", r"$\ge$"), ("≈", r"$\approx$"), ("×", r"$\times$"), ("−", r"$-$"),
    ("±", r"$\pm$"), ("∞", r"$\infty$"), ("→", r"$\to$"), ("‖", r"$\|$"), ("·", r"$\cdot$"),
    ("²", r"$^2$"), ("³", r"$^3$"), ("⁻¹", r"$^{-1}$"), ("∈", r"$\in$"), ("∪", r"$\cup$"),
    ("≠", r"$\neq$"), ("½", r"$\frac12$"), ("◆", r"$\diamond$"), ("°", r"$^\circ$"),
    ("–", "--"), ("—", "---"), ("’", "'"), ("“", "``"), ("”", "''"), ("…", r"\dots{}"), ("̇", ""),
]
_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
            "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def tex_text(text: str) -> str:
    """Plain Unicode text → LaTeX (specials escaped, symbols as math, **bold** and `code` kept)."""
    out = []
    # split out `code` spans and **bold** spans first
    for part in re.split(r"(`[^`]+`|\*\*[^*]+\*\*)", str(text)):
        if part.startswith("`") and part.endswith("`") and len(part) > 1:
            out.append(r"\texttt{" + _escape(part[1:-1]) + "}")
        elif part.startswith("**") and part.endswith("**") and len(part) > 3:
            out.append(r"\textbf{" + _escape(part[2:-2]) + "}")
        else:
            out.append(_escape(part))
    s = "".join(out)
    s = s.replace("$$", "")  # adjacent math pieces merge
    return s


def _escape(s: str) -> str:
    s = "".join(_SPECIAL.get(ch, ch) for ch in s)
    for u, t in _SYMBOLS:
        s = s.replace(u, t)
    # anything else outside ASCII: drop accents, keep the text printable by pdflatex
    return "".join(ch if ord(ch) < 128 else "?" for ch in s)


TEXT_WIDTH_CHARS = 110  # characters of \small text (plus column separation) across a 17 cm text width


def column_spec(header, rows) -> str:
    """LaTeX column types that fit the text width without shrinking: short columns ``l``, and when the
    natural width would overflow, the widest columns wrapped as ``p{…}`` in proportion to their text."""
    cols = list(zip(header, *rows)) if rows else [(h,) for h in header]
    width = [max(len(str(c)) for c in col) + 3 for col in cols]  # + column separation
    if sum(width) <= TEXT_WIDTH_CHARS:
        return "l" * len(width)
    spare = TEXT_WIDTH_CHARS
    fixed = {}
    # narrow columns keep their natural width; the rest share what is left, by their length
    for k in sorted(range(len(width)), key=width.__getitem__):
        if width[k] * (len(width) - len(fixed)) <= spare:
            fixed[k] = width[k]
            spare -= width[k]
    wide = [k for k in range(len(width)) if k not in fixed]
    total = sum(width[k] for k in wide)
    spec = []
    for k in range(len(width)):
        if k in fixed:
            spec.append("l")
        else:
            frac = max(spare * width[k] / total - 3, 4) / TEXT_WIDTH_CHARS
            spec.append(r">{\raggedright\arraybackslash}p{" + f"{frac:.3f}" + r"\linewidth}")
    return "".join(spec)


@dataclass
class Doc:
    title: str
    subtitle: str = ""
    items: list = field(default_factory=list)

    def h(self, level: int, text: str):
        self.items.append(("h", level, text))

    def p(self, text: str):
        self.items.append(("p", text))

    def bullets(self, lines):
        self.items.append(("ul", list(lines)))

    def table(self, caption: str, header, rows, *, note: str = ""):
        self.items.append(("table", caption, list(header), [list(r) for r in rows], note))

    def figure(self, path: str, caption: str, width: float = 0.95):
        self.items.append(("fig", path, caption, width))

    def refs(self, entries):
        self.items.append(("refs", list(entries)))

    def label(self, name: str):
        """A LaTeX label at this point (e.g. ``body-end``: its page number is the body's length)."""
        self.items.append(("label", name))

    def appendix(self):
        """Everything after this is appendix (LaTeX letters its sections A, B, …)."""
        self.items.append(("appendix",))

    # ---------------------------------------------------------------------------------------------
    def markdown(self) -> str:
        lines = [f"# {self.title}", ""]
        if self.subtitle:
            lines += [f"*{self.subtitle}*", ""]
        nfig = ntab = 0
        for it in self.items:
            kind = it[0]
            if kind == "h":
                lines += ["#" * (it[1] + 1) + " " + it[2], ""]
            elif kind == "p":
                lines += [it[1], ""]
            elif kind == "ul":
                lines += [f"- {x}" for x in it[1]] + [""]
            elif kind == "table":
                ntab += 1
                _, cap, header, rows, note = it
                lines += [f"**Table {ntab}.** {cap}", ""]
                lines.append("| " + " | ".join(header) + " |")
                lines.append("|" + "|".join("---" for _ in header) + "|")
                lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
                lines += [""] + ([note, ""] if note else [])
            elif kind == "fig":
                nfig += 1
                _, path, cap, _w = it
                lines += [f"![Figure {nfig}: {cap}]({path})", "", f"*Figure {nfig}.* {cap}", ""]
            elif kind == "refs":
                lines += [f"{k + 1}. {r}" for k, r in enumerate(it[1])] + [""]
            # "label" and "appendix" only mark places in the LaTeX
        return "\n".join(lines)

    def latex(self) -> str:
        out = [r"\documentclass[10pt,a4paper]{article}",
               r"\usepackage[T1]{fontenc}",
               r"\IfFileExists{lmodern.sty}{\usepackage{lmodern}}{}",  # scalable fonts, if installed
               r"\usepackage[margin=2cm]{geometry}",
               r"\usepackage{graphicx}",
               r"\usepackage{amsmath}",
               r"\usepackage{float}",
               r"\usepackage{array}",
               r"\usepackage[hidelinks]{hyperref}",
               r"\setlength{\parskip}{0.5em}\setlength{\parindent}{0pt}",
               r"\title{" + tex_text(self.title) + "}",
               r"\author{}",
               r"\date{\small " + tex_text(self.subtitle) + "}",  # \author sets one unbreakable line
               r"\begin{document}", r"\maketitle"]
        sec = {1: "section", 2: "subsection", 3: "subsubsection"}
        appendix = False
        for it in self.items:
            kind = it[0]
            if kind == "h":
                title = re.sub(r"^\(?\d+\)?\.?\s+", "", it[2]) if it[1] == 1 else it[2]
                if appendix and it[1] == 1:
                    title = re.sub(r"^Appendix [A-Z]\.?\s+", "", title)
                out.append("\\" + sec.get(it[1], "paragraph") + "{" + tex_text(title) + "}")
            elif kind == "p":
                out.append(tex_text(it[1]) + "\n")
            elif kind == "ul":
                out.append(r"\begin{itemize}")
                out += [r"\item " + tex_text(x) for x in it[1]]
                out.append(r"\end{itemize}")
            elif kind == "table":
                _, cap, header, rows, note = it
                out += [r"\begin{table}[H]\centering\small",
                        r"\caption{" + tex_text(cap) + "}",
                        r"\begin{tabular}{" + column_spec(header, rows) + "}", r"\hline",
                        " & ".join(tex_text(h) for h in header) + r" \\ \hline"]
                out += [" & ".join(tex_text(c) for c in r) + r" \\" for r in rows]
                out += [r"\hline", r"\end{tabular}"]
                if note:
                    out.append(r"\par\smallskip\begin{minipage}{\linewidth}\footnotesize " + tex_text(note)
                               + r"\end{minipage}")
                out.append(r"\end{table}")
            elif kind == "fig":
                _, path, cap, w = it
                out += [r"\begin{figure}[H]\centering",
                        rf"\includegraphics[width={w:.2f}\linewidth]{{{path}}}",
                        r"\caption{" + tex_text(cap) + "}", r"\end{figure}"]
            elif kind == "label":
                out.append(r"\label{" + it[1] + "}")
            elif kind == "appendix":
                out.append(r"\appendix")
                appendix = True
            elif kind == "refs":
                out.append(r"\begin{enumerate}")
                out += [r"\item " + tex_text(r) for r in it[1]]
                out.append(r"\end{enumerate}")
        out.append(r"\end{document}")
        return "\n".join(out) + "\n"
