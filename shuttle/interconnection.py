"""Open-loop interconnections ``olic`` (weighted, for analysis/synthesis) and ``olsim`` (unweighted, for
time simulation), and the lower LFT that closes them with a controller.

Both are assembled like the toolbox's ``sysic``: all blocks are appended into one block-diagonal system
``G`` (outputs ``y_G = C x + D u_G``), and two constant matrices say how every block input and every
external output is a linear combination of block outputs and external inputs,

    u_G = Q y_G + R w,        z = S y_G + T w.

Eliminating ``y_G = (I − D Q)⁻¹ (C x + D R w)`` gives the interconnection without any minimal-realisation
step, so the state count is exactly the sum of the blocks' states (23 for ``olic`` with the delays, 19
without; 14/10 for ``olsim``) and the channel order is exactly the one listed in
``shared/reference/shuttle-model-data.md`` (1-based):

``olic`` inputs: 1–9 perturbation inputs, 10–13 normalised noises p, r, n_y, φ, 14 normalised gust,
15 normalised bank-angle command, 16 elevon command, 17 rudder command.
``olic`` outputs: 1–9 perturbation outputs ``W_R·[β, θ_ele, θ_rud]``, 10–12 weighted errors (n_y, r − 0.037φ,
φ − φ_ideal), 13–18 weighted actuator errors, 19 bank-angle command, 20–23 measured p, r, n_y, φ.

``olsim`` inputs: 1–9 perturbation inputs, 10 gust (ft/s), 11 φ command (rad), 12–13 elevon/rudder command.
``olsim`` outputs: 1–9 perturbation outputs, 10–13 ``φ, n_y, r − 0.037φ, φ − φ_ideal``, 14–19 elevon and
rudder ``[θ, θ̇, θ̈]``, 20–24 the controller's inputs ``φ_cmd, p, r, n_y, φ``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import control
import numpy as np

from mubounds.synthesis.hinf import frequency_response, lower_lft  # noqa: F401  (frequency_response re-exported)

from . import weights as wts
from .actuators import ActuatorCase, get_case
from .aircraft import W_L, W_R, acnom

__all__ = ["NMEAS", "NCON", "MEASUREMENTS", "CONTROLS", "PERT_IN", "PERT_OUT", "OLIC_INPUTS", "OLIC_OUTPUTS",
           "OLSIM_INPUTS", "OLSIM_OUTPUTS", "CL_PERT", "CL_PERF_OUT", "CL_PERF_IN", "BLK_RS_COMPLEX",
           "BLK_RS_REAL", "BLK_PERF", "BLK_RP", "olic", "olsim", "select", "closed_loop", "hinf_plant"]

#: Controller interface (both interconnections): K reads the last 5 outputs, drives the last 2 inputs.
NMEAS = 5
NCON = 2
MEASUREMENTS = ("phi_cmd", "p_meas", "r_meas", "ny_meas", "phi_meas")
CONTROLS = ("u_ele", "u_rud")

PERT_IN = tuple(f"pert_in{k}" for k in range(1, 10))
PERT_OUT = tuple(f"pert_out{k}" for k in range(1, 10))
OLIC_INPUTS = PERT_IN + ("eta_p", "eta_r", "eta_ny", "eta_phi", "eta_gust", "eta_phi_cmd") + CONTROLS
OLIC_OUTPUTS = PERT_OUT + ("e_ny", "e_turn", "e_bank", "e_ele", "e_ele_dot", "e_ele_ddot",
                           "e_rud", "e_rud_dot", "e_rud_ddot") + MEASUREMENTS
OLSIM_INPUTS = PERT_IN + ("gust", "phi_cmd_in") + CONTROLS
OLSIM_OUTPUTS = PERT_OUT + ("phi", "ny", "turn_err", "bank_err",
                            "theta_ele", "theta_ele_dot", "theta_ele_ddot",
                            "theta_rud", "theta_rud_dot", "theta_rud_ddot") + MEASUREMENTS

#: 0-based channel groups of the closed loop ``closed_loop(olic(...), K)`` (18 outputs × 15 inputs).
CL_PERT = slice(0, 9)          # rows and columns of the 9 real aero uncertainties
CL_PERF_OUT = slice(9, 18)     # weighted errors (seed: sel(clp, 10:18, ...))
CL_PERF_IN = slice(9, 15)      # normalised exogenous signals (seed: sel(clp, ..., 10:15))

#: μ-Tools block structures of the closed loop's channels (the single source for every analysis)
BLK_RS_COMPLEX = [[1, 1]] * 9             # the 9 aero parameters as complex scalars (guide figure 7-38)
BLK_RS_REAL = [[-1, 0]] * 9               # ... as real scalars (figure 7-39)
BLK_PERF = [[6, 9]]                        # the performance block: Δ 6×9 for the 9×6 channel CL_PERF_OUT × CL_PERF_IN
BLK_RP = BLK_RS_REAL + BLK_PERF            # robust performance (figure 7-40)


class _Wiring:
    """Tiny ``sysic``: named blocks, external inputs, and linear equations between signals.

    Block signals are called ``"block.signal"`` (from each block's own input/output labels); external
    inputs are plain names. Every block input and every external output is a weighted sum of block
    outputs and external inputs; anything left unwired is an error rather than a silent zero.
    """

    def __init__(self, inputs: Sequence[str]):
        self.inputs = list(inputs)
        self.blocks: list[tuple[str, control.StateSpace]] = []
        self.in_eq: dict[str, Mapping[str, float]] = {}
        self.out_eq: list[tuple[str, Mapping[str, float]]] = []

    def add(self, name: str, sys: control.StateSpace) -> None:
        self.blocks.append((name, sys))

    def connect(self, dest: str, sources: Mapping[str, float]) -> None:
        if dest in self.in_eq:
            raise ValueError(f"block input {dest} wired twice")
        self.in_eq[dest] = sources

    def output(self, name: str, sources: Mapping[str, float]) -> None:
        self.out_eq.append((name, sources))

    def build(self, name: str) -> control.StateSpace:
        blk_in = [f"{b}.{s}" for b, sys in self.blocks for s in sys.input_labels]
        blk_out = [f"{b}.{s}" for b, sys in self.blocks for s in sys.output_labels]
        states = [f"{b}.{s}" for b, sys in self.blocks for s in sys.state_labels]
        a = _blockdiag([sys.A for _, sys in self.blocks])
        b = _blockdiag([sys.B for _, sys in self.blocks])
        c = _blockdiag([sys.C for _, sys in self.blocks])
        d = _blockdiag([sys.D for _, sys in self.blocks])
        missing = [s for s in blk_in if s not in self.in_eq]
        unknown = [s for s in self.in_eq if s not in blk_in]
        if missing or unknown:
            raise ValueError(f"{name}: unwired block inputs {missing}, unknown destinations {unknown}")
        out_idx = {s: i for i, s in enumerate(blk_out)}
        ext_idx = {s: i for i, s in enumerate(self.inputs)}

        def rows(equations):
            m_y = np.zeros((len(equations), len(blk_out)))
            m_w = np.zeros((len(equations), len(self.inputs)))
            for i, eq in enumerate(equations):
                for src, gain in eq.items():
                    if src in out_idx:
                        m_y[i, out_idx[src]] += gain
                    elif src in ext_idx:
                        m_w[i, ext_idx[src]] += gain
                    else:
                        raise ValueError(f"{name}: unknown signal {src!r}")
            return m_y, m_w

        q, r = rows([self.in_eq[s] for s in blk_in])
        s_, t = rows([eq for _, eq in self.out_eq])
        used = np.any(r != 0, axis=0) | np.any(t != 0, axis=0)
        if not used.all():
            raise ValueError(f"{name}: external inputs never used: "
                             f"{[self.inputs[i] for i in np.flatnonzero(~used)]}")
        # y_G = C x + D (Q y_G + R w)  ⇒  y_G = E (C x + D R w),  E = (I − D Q)⁻¹ (algebraic loops only
        # through feedthrough terms; the wiring here has none that close on themselves, so E is exact).
        e = np.linalg.inv(np.eye(len(blk_out)) - d @ q)
        ec, edr = e @ c, e @ d @ r
        a_cl = a + b @ q @ ec
        b_cl = b @ (q @ edr + r)
        c_cl = s_ @ ec
        d_cl = s_ @ edr + t
        return control.ss(a_cl, b_cl, c_cl, d_cl, states=states, inputs=list(self.inputs),
                          outputs=[n for n, _ in self.out_eq], name=name)


def _blockdiag(mats):
    """Block-diagonal stack that respects empty blocks (a static block has a 0×0 A, 0×m B, ...)."""
    mats = [np.asarray(m, dtype=float) for m in mats]
    out = np.zeros((sum(m.shape[0] for m in mats), sum(m.shape[1] for m in mats)))
    i = j = 0
    for m in mats:
        out[i:i + m.shape[0], j:j + m.shape[1]] = m
        i, j = i + m.shape[0], j + m.shape[1]
    return out


def _wire_aircraft(w: _Wiring, case: ActuatorCase) -> None:
    """Blocks and equations shared by olic and olsim: aircraft, actuators, perturbation channels."""
    w.add("ac", acnom())
    w.add("ele", case.elevon.model("elevon"))
    w.add("rud", case.rudder.model("rudder"))
    for i in range(3):  # pert_in (3) = W_L · (9 perturbation inputs)
        w.connect(f"ac.pert{i + 1}i", {PERT_IN[k]: W_L[i, k] for k in range(9) if W_L[i, k] != 0})
    w.connect("ac.theta_ele", {"ele.theta": 1.0})
    w.connect("ac.theta_rud", {"rud.theta": 1.0})
    w.connect("ele.u", {"u_ele": 1.0})
    w.connect("rud.u", {"u_rud": 1.0})
    for k in range(9):  # perturbation outputs (9) = W_R · [beta, theta_ele, theta_rud]
        w.output(PERT_OUT[k], {f"ac.pert{j + 1}o": W_R[k, j] for j in range(3) if W_R[k, j] != 0})


def olic(case: "str | ActuatorCase" = "original") -> control.StateSpace:
    """Weighted open-loop interconnection: 17 inputs, 23 outputs, 23 states (19 without the delays).

    Channel order and names: :data:`OLIC_INPUTS`, :data:`OLIC_OUTPUTS` (see the module docstring).
    """
    case = get_case(case)
    w = _Wiring(OLIC_INPUTS)
    _wire_aircraft(w, case)
    for blk, sys in (("w_gust", wts.w_gust()), ("wn_p", wts.w_noise_p()), ("wn_r", wts.w_noise_r()),
                     ("wn_ny", wts.w_noise_ny()), ("wn_phi", wts.w_noise_phi()),
                     ("w_cmd", wts.w_phi_cmd()), ("ideal", wts.ideal_model()),
                     ("wp_ny", wts.w_perf_ny()), ("wp_turn", wts.w_perf_turn()),
                     ("wp_bank", wts.w_perf_bank())):
        w.add(blk, sys)
    w.connect("w_gust.u", {"eta_gust": 1.0})
    w.connect("ac.gust", {"w_gust.y": 1.0})
    for k in wts.NOISE_ORDER:
        w.connect(f"wn_{k}.u", {f"eta_{k}": 1.0})
    w.connect("w_cmd.u", {"eta_phi_cmd": 1.0})
    w.connect("ideal.u", {"w_cmd.y": 1.0})
    w.connect("wp_ny.u", {"ac.ny": 1.0})
    w.connect("wp_turn.u", {"ac.r": 1.0, "ac.phi": -wts.TURN_COORDINATION})
    w.connect("wp_bank.u", {"ac.phi": 1.0, "ideal.y": -1.0})
    w.output("e_ny", {"wp_ny.y": 1.0})
    w.output("e_turn", {"wp_turn.y": 1.0})
    w.output("e_bank", {"wp_bank.y": 1.0})
    act = [f"{s}.{o}" for s in ("ele", "rud") for o in ("theta", "theta_dot", "theta_ddot")]
    for i, name in enumerate(OLIC_OUTPUTS[12:18]):
        w.output(name, {act[j]: wts.W_ACT[i, j] for j in range(6) if wts.W_ACT[i, j] != 0})
    w.output("phi_cmd", {"w_cmd.y": 1.0})
    for k in wts.NOISE_ORDER:
        w.output(f"{k}_meas", {f"ac.{k}": 1.0, f"wn_{k}.y": 1.0})
    sys = w.build(f"olic[{case.name}]")
    _check_states(sys, 15 + case.nstates, "olic")
    return sys


def olsim(case: "str | ActuatorCase" = "original") -> control.StateSpace:
    """Unweighted simulation interconnection: 13 inputs, 24 outputs, 14 states (10 without the delays).

    No noises; the gust (ft/s) and the bank-angle command (rad) enter unweighted. Names:
    :data:`OLSIM_INPUTS`, :data:`OLSIM_OUTPUTS`.
    """
    case = get_case(case)
    w = _Wiring(OLSIM_INPUTS)
    _wire_aircraft(w, case)
    w.add("ideal", wts.ideal_model())
    w.connect("ac.gust", {"gust": 1.0})
    w.connect("ideal.u", {"phi_cmd_in": 1.0})
    w.output("phi", {"ac.phi": 1.0})
    w.output("ny", {"ac.ny": 1.0})
    w.output("turn_err", {"ac.r": 1.0, "ac.phi": -wts.TURN_COORDINATION})
    w.output("bank_err", {"ac.phi": 1.0, "ideal.y": -1.0})
    for surf in ("ele", "rud"):
        for o, suffix in (("theta", ""), ("theta_dot", "_dot"), ("theta_ddot", "_ddot")):
            w.output(f"theta_{surf}{suffix}", {f"{surf}.{o}": 1.0})
    w.output("phi_cmd", {"phi_cmd_in": 1.0})
    for k in wts.NOISE_ORDER:
        w.output(f"{k}_meas", {f"ac.{k}": 1.0})
    sys = w.build(f"olsim[{case.name}]")
    _check_states(sys, 6 + case.nstates, "olsim")
    return sys


def _check_states(sys, expected, what):
    """Guard the promises of the module docstring (cheap, so done on every build)."""
    if sys.nstates != expected:  # a realisation step somewhere dropped or added states
        raise AssertionError(f"{what} has {sys.nstates} states, expected {expected}")
    names = (OLIC_INPUTS, OLIC_OUTPUTS) if what == "olic" else (OLSIM_INPUTS, OLSIM_OUTPUTS)
    if tuple(sys.input_labels) != names[0] or tuple(sys.output_labels) != names[1]:
        raise AssertionError(f"{what} channel names differ from the documented order")


def select(P: control.StateSpace, outputs, inputs, name: str | None = None) -> control.StateSpace:
    """Sub-system with the given 0-based output and input indices (slices or sequences), states kept.

    ``select(olic(), range(9, 23), range(9, 17))`` is the seed's ``sel(olic, 10:23, 10:17)``.
    """
    oi = np.arange(P.noutputs)[outputs] if isinstance(outputs, slice) else np.asarray(list(outputs), int)
    ii = np.arange(P.ninputs)[inputs] if isinstance(inputs, slice) else np.asarray(list(inputs), int)
    return control.ss(P.A, P.B[:, ii], P.C[oi, :], P.D[np.ix_(oi, ii)], states=list(P.state_labels),
                      inputs=[P.input_labels[i] for i in ii], outputs=[P.output_labels[i] for i in oi],
                      name=name or f"{P.name}_sel")


def closed_loop(P: control.StateSpace, K: control.StateSpace) -> control.StateSpace:
    """Lower LFT ``F_l(P, K)`` (the seed's ``starp(P, K, 5, 2)``).

    K reads the last ``K.ninputs`` outputs of P (for ``olic``/``olsim``: φ_cmd, p, r, n_y, φ in that order)
    and drives its last ``K.noutputs`` inputs (elevon, rudder command). The result keeps the remaining
    channels in P's order and names: 18×15 for ``olic``, 19×11 for ``olsim``; states ``[x_P; x_K]``.
    """
    return lower_lft(P, K)


def hinf_plant(case: "str | ActuatorCase" = "original") -> control.StateSpace:
    """``olic`` without the uncertainty channels: 14 outputs (10–23) × 8 inputs (10–17), 1-based."""
    return select(olic(case), slice(9, 23), slice(9, 17), name=f"olic_h[{get_case(case).name}]")
