"""A tiny document model rendered both as Markdown and as self-contained LaTeX (the report).

Text is written once, in plain Unicode (μ, σ̄, α, ≤ …); :func:`tex_text` escapes it and turns the symbols
into LaTeX math, so both renderings carry the same words and numbers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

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
        return "\n".join(lines)

    def latex(self) -> str:
        out = [r"\documentclass[10pt,a4paper]{article}",
               r"\usepackage[T1]{fontenc}",
               r"\usepackage[margin=2cm]{geometry}",
               r"\usepackage{graphicx}",
               r"\usepackage{amsmath}",
               r"\usepackage{float}",
               r"\usepackage[hidelinks]{hyperref}",
               r"\setlength{\parskip}{0.5em}\setlength{\parindent}{0pt}",
               r"\title{" + tex_text(self.title) + "}",
               r"\author{" + tex_text(self.subtitle) + "}",
               r"\date{}",
               r"\begin{document}", r"\maketitle"]
        sec = {1: "section", 2: "subsection", 3: "subsubsection"}
        for it in self.items:
            kind = it[0]
            if kind == "h":
                title = re.sub(r"^\(?\d+\)?\.?\s+", "", it[2]) if it[1] == 1 else it[2]
                out.append("\\" + sec.get(it[1], "paragraph") + "{" + tex_text(title) + "}")
            elif kind == "p":
                out.append(tex_text(it[1]) + "\n")
            elif kind == "ul":
                out.append(r"\begin{itemize}")
                out += [r"\item " + tex_text(x) for x in it[1]]
                out.append(r"\end{itemize}")
            elif kind == "table":
                _, cap, header, rows, note = it
                spec = "l" * len(header)
                out += [r"\begin{table}[H]\centering\small",
                        r"\caption{" + tex_text(cap) + "}",
                        r"\resizebox{\linewidth}{!}{%",
                        r"\begin{tabular}{" + spec + "}", r"\hline",
                        " & ".join(tex_text(h) for h in header) + r" \\ \hline"]
                out += [" & ".join(tex_text(c) for c in r) + r" \\" for r in rows]
                out += [r"\hline", r"\end{tabular}}"]
                if note:
                    out.append(r"\par\footnotesize " + tex_text(note))
                out.append(r"\end{table}")
            elif kind == "fig":
                _, path, cap, w = it
                out += [r"\begin{figure}[H]\centering",
                        rf"\includegraphics[width={w:.2f}\linewidth]{{{path}}}",
                        r"\caption{" + tex_text(cap) + "}", r"\end{figure}"]
            elif kind == "refs":
                out.append(r"\begin{enumerate}")
                out += [r"\item " + tex_text(r) for r in it[1]]
                out.append(r"\end{enumerate}")
        out.append(r"\end{document}")
        return "\n".join(out) + "\n"
