r"""Where to branch: the sensitivity of a node's LMI bound to the width of each real parameter.

With the node's scalings fixed, ``u² = λ_max(H, P_w)``, ``H = M̂ᴴ P_z M̂ + j(M̂ᴴ G − Gᴴ M̂)``. Scaling the
radius of real block i by ``e^t`` multiplies the columns ``w_i`` of ``M̂`` by ``e^t``, so with ``v`` the top
generalised eigenvector (``vᴴ P_w v = 1``) and ``E_i`` the projector on those columns

.. math:: \frac{\partial u^2}{\partial t_i} = v^H\bigl(E_i H_0 + H_0 E_i + j(E_i \hat M^H G - G^H \hat M E_i)\bigr)v,
          \qquad H_0 = \hat M^H P_z \hat M ,

the μ-sensitivity SMAC's branch and bound uses. Only the choice of the split depends on it, never a bound.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..structure import BlockStructure
from ._box import real_blocks

__all__ = ["sensitivities", "branch_index"]


def sensitivities(Mh: np.ndarray, s: BlockStructure, scalings) -> np.ndarray | None:
    """``∂u²/∂ log ρ_i`` for every real block (None when the pencil cannot be evaluated)."""
    pz, pw, g = scalings.pz, scalings.pw, scalings.g
    H0 = Mh.conj().T @ pz @ Mh
    J = np.zeros_like(H0) if g is None else 1j * (Mh.conj().T @ g)
    H = H0 + J + J.conj().T
    try:
        _, V = sla.eigh(0.5 * (H + H.conj().T), 0.5 * (pw + pw.conj().T), subset_by_index=[s.m - 1, s.m - 1])
    except (np.linalg.LinAlgError, ValueError):
        return None
    v = V[:, 0]
    Hv = H0 @ v + J @ v
    out = []
    for i in real_blocks(s):
        w = s.w_slice(i)
        # vᴴ(E H0 + H0 E)v + vᴴ(E J + (E J)ᴴ)v with J = jM̂ᴴG: 2 Re(v_wᴴ (H0 v)_w + v_wᴴ (J v)_w)
        out.append(2.0 * float(np.real(np.vdot(v[w], Hv[w]))))
    return np.array(out)


def branch_index(box, sens: np.ndarray | None) -> int:
    """The parameter to split: largest sensitivity, or the widest one when the sensitivities say nothing."""
    if sens is not None and np.all(np.isfinite(sens)) and np.max(sens) > 0:
        return int(np.argmax(sens))
    return int(np.argmax(box.radius))
