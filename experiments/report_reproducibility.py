"""The report's wording for :mod:`experiments.reproducibility` and the provenance record: which digits mean
something, and what environment produced them."""

from __future__ import annotations

from .document import Doc

__all__ = ["reproducibility_sentence", "reproducibility_section"]

_NAMES = {"np": "NP σ̄", "rs_complex": "RS complex μ", "rs_real": "RS real μ", "rp": "RP μ"}
_APPENDIX = "Appendix B"


def _e(x) -> str:
    return "0" if x == 0 else f"{x:.1e}"


def reproducibility_sentence(rep: dict, *, pointer: bool = True) -> str:
    """One sentence: how many digits are reproducible (empty without a measurement); ``pointer`` adds where
    the measurement is described."""
    if not rep:
        return ""
    where = f" ({_APPENDIX})" if pointer else ""
    if rep["digits"] is None:
        return f"Regenerating k_h moved none of its numbers in this environment{where}."
    return (f"Regenerating k_h, here and from rounding-level perturbed data, moves its bounds by up to "
            f"{_e(rep['max_rel'])} (relative): about {rep['digits']} significant digits of each number are "
            f"reproducible across environments, and the tables print 4{where}.")


def reproducibility_section(doc: Doc, provenance: dict | None, rep: dict) -> None:
    """Appendix: the regeneration measurements and the provenance table."""
    doc.h(1, "Appendix B. Reproducibility and provenance")
    doc.p("k_h is the H∞ central controller one bisection step (0.1) above the optimal γ, where the Riccati "
          "solutions are ill-conditioned: another LAPACK or BLAS build, or another CPU kernel, rounds them "
          "differently and moves every number computed with k_h. Two measurements tell how much.")
    regen, rnd = (rep or {}).get("regenerated") or {}, (rep or {}).get("rounding") or {}
    if regen:
        c = regen.get("controller") or {}
        text = ("Regenerated here: k_h designed again on the original case (k_h_resynth) and analysed beside the "
                "stored file")
        if c:
            text += f"; γ {c['gamma_regenerated']:.6g} (stored {c['gamma_stored']:.6g}), frequency response "
            text += ("identical to the stored one" if c["response_rel_diff"] == 0 else
                     f"within {_e(c['response_rel_diff'])} of the stored one (largest σ̄ of the difference over "
                     f"1e-2 to 1e3 rad/s, relative to the largest σ̄ of k_h)")
        doc.p(text + ".")
        rows = [[_NAMES.get(a, a), f"{v['upper_stored']:.8g} / {v['lower_stored']:.8g}",
                 f"{v['upper_regenerated']:.8g} / {v['lower_regenerated']:.8g}",
                 f"{_e(v['upper_rel'])} / {_e(v['lower_rel'])}"]
                for a, v in regen["analyses"].items()]
        doc.table("Stored vs regenerated k_h, original case: peak upper / lower bounds.",
                  ["analysis", "stored k_h", "regenerated", "relative change"], rows)
    if rnd:
        doc.p(f"Rounding-level perturbation: k_h designed {rnd['trials']} times from the H∞ plant with every "
              f"state-space entry multiplied by 1 + {rnd['ulps']:g}·eps·u (eps = 2.2e-16, the machine epsilon; u "
              f"uniform in [−1, 1], seed "
              f"{rnd['seed']}), in effect what another build's rounding does: γ "
              f"{', '.join(f'{g:.6g}' for g in rnd['gammas'])}, responses within {_e(rnd['response_rel_diff'])} "
              f"of the stored k_h.")
        rows = [[_NAMES.get(a, a), f"{rnd['omega'][a]:.4g}", f"{rnd['stored'][a]:.8g}",
                 _e(rnd["bound_rel_diff"][a])] for a in rnd["stored"]]
        doc.table("Bounds of the perturbed designs vs the stored k_h at its peak frequencies (upper bounds at "
                  "rtol 1e-9).", ["analysis", "ω (rad/s)", "stored k_h", "largest relative change"], rows,
                  note=reproducibility_sentence(rep, pointer=False))
    if provenance:
        git = provenance.get("git")
        rev = ("not a git checkout" if not git else
               git["commit"][:12] + (" (uncommitted changes)" if git["dirty"] else ""))
        rows = [["Python", provenance["python"]], ["platform", provenance["platform"]],
                ["BLAS", provenance["blas"]], ["git revision", rev]]
        rows += [[k, v] for k, v in provenance["packages"].items()]
        rows += [[f"{k} file", f"{v['file']}, sha256 {v['sha256'][:16]}…"]
                 for k, v in provenance["controllers"].items()]
        doc.table("Environment of the run that computed the numbers (full hashes in summary.json).",
                  ["item", "value"], rows)
