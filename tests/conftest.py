import os

# One BLAS thread per process (see the Makefile): set before numpy is imported by any test module.
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


def crandn(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


def independent_gap(M, blk, W, value):
    r"""The certified gap of an upper bound ``value`` recomputed here from its dual ``W`` by the weak-duality
    formula, without the package's duality code: ``W ⪰ 0``, for each real scalar block
    ``⟨j(Mᴴ E_k − E_kᴴ M), W⟩ = 0`` (relative), and ``β_dual = min_i (z_i/w_i)^{1/2}`` with
    ``z_i = tr(M W Mᴴ)_{z_i}``, ``w_i = tr W_{w_i}``. Returns ``1 − β_dual/value`` (None if W is no certificate)."""
    from mubounds import as_structure

    s = as_structure(blk)
    W = 0.5 * (W + W.conj().T)
    tr = float(np.trace(W).real)
    if tr <= 0 or np.linalg.eigvalsh(W)[0] < -1e-10 * tr:
        return None
    MW = M @ W
    for i, b in enumerate(s.blocks):
        if b.is_real:
            zs, ws = s.z_slice(i), s.w_slice(i)
            c = 2 * np.imag(np.trace(MW[zs, ws]))   # ⟨j(MᴴE − EᴴM), W⟩ = −2 Im tr((MW)_{z,w})
            if abs(c) > 1e-9 * np.linalg.norm(M, 2) * tr:
                return None
    Z = MW @ M.conj().T
    ratios = []
    for i in range(len(s.blocks)):
        zi, wi = float(np.trace(Z[s.z_slice(i), s.z_slice(i)]).real), float(np.trace(W[s.w_slice(i), s.w_slice(i)]).real)
        if wi > 1e-14 * tr:
            ratios.append(zi / wi)
    return 1.0 - float(np.sqrt(max(min(ratios), 0.0))) / value
