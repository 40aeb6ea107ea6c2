"""Typed views of the study's results, with exact JSON round-trips.

The analyses return plain dicts and the files hold their JSON form (:func:`experiments.common.jsonable`:
±∞ as ``"inf"``/``"-inf"``, NaN as ``null``); every consumer may keep reading those dicts. These frozen
dataclasses are the typed reading of the part that matters most, a frequency-domain result's peak:

* :class:`FrequencyPeak` — ``upper``, ``lower``, ``omega``, ``lower_omega`` of the ``np``, ``rs_complex``,
  ``rs_real`` and ``rp`` results, with the whole-axis :class:`Certificate` (``certified``) and the branch and
  bound at the peak :class:`BnbPeak` (``bnb``, with its :class:`BnbPoint` per frequency) where present;
  :meth:`FrequencyPeak.summary_entry` is that peak's entry in summary.json.

``from_json`` reads the JSON form (numbers through :func:`experiments.common.num`, so ``"inf"`` is ∞ again)
and ``to_json`` writes it back: ``X.from_json(d).to_json() == d`` for the nested records (keys a record
does not know are kept in its ``extra``) and for the peak keys of a result (:meth:`FrequencyPeak.peak_json`).
A value without the record's shape raises :class:`RecordError`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

from .common import finite, jsonable, num

__all__ = ["RecordError", "Certificate", "BnbPoint", "BnbPeak", "FrequencyPeak"]


class RecordError(ValueError):
    """A JSON value that does not have a record's shape (a missing key, a wrong type)."""


# --------------------------------------------------------------------------------------------------
# codecs: (decode JSON → Python, encode Python → JSON) per field

def _number(v) -> float:
    """A JSON number, ``"inf"``/``"-inf"`` or ``null`` (NaN) → float."""
    if isinstance(v, bool) or not (v is None or isinstance(v, (int, float, str))):
        raise TypeError(f"expected a number, got {v!r}")
    return num(v)


def _typed(kind):
    """Decoder accepting exactly JSON values of Python type ``kind`` (no bool for int)."""
    def decode(v):
        if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
            raise TypeError(f"expected {kind.__name__}, got {v!r}")
        return v
    return decode


def _numbers(v) -> tuple:
    """A JSON list of numbers → tuple of floats."""
    if not isinstance(v, list):
        raise TypeError(f"expected a list, got {v!r}")
    return tuple(_number(x) for x in v)


def _rows(v) -> tuple:
    """A JSON list of lists of numbers → tuple of tuples of floats."""
    if not isinstance(v, list):
        raise TypeError(f"expected a list of rows, got {v!r}")
    return tuple(_numbers(r) for r in v)


def _object(v) -> dict:
    """A JSON object, kept as it is (its own JSON form)."""
    if not isinstance(v, Mapping):
        raise TypeError(f"expected an object, got {v!r}")
    return dict(v)


def _list_of(record):
    """Decoder of a JSON list of ``record`` objects."""
    def decode(v):
        if not isinstance(v, list):
            raise TypeError(f"expected a list, got {v!r}")
        return tuple(record.from_json(x) for x in v)
    return decode


NUMBER = (_number, jsonable)
INT, BOOL, STR = ((_typed(t), t) for t in (int, bool, str))
NUMBERS = (_numbers, jsonable)
ROWS = (_rows, jsonable)
OBJECT = (_object, dict)


def _record(get_cls):
    """Codec of a nested record; ``get_cls()`` returns its class (looked up when decoding, so the class
    may be defined after the field that holds it)."""
    return (lambda v: get_cls().from_json(v), lambda r: r.to_json())


def _records(get_cls):
    """Codec of a list of nested records (``get_cls`` as for :func:`_record`)."""
    return (lambda v: _list_of(get_cls())(v), lambda rs: [r.to_json() for r in rs])


def _f(codec, *, optional: bool = False):
    """A record field with its JSON codec; ``optional`` fields are ``None`` when their key is absent."""
    if optional:
        return field(default=None, metadata={"codec": codec})
    return field(metadata={"codec": codec})


class _Json:
    """``from_json``/``to_json`` for a frozen dataclass whose fields carry a codec (:func:`_f`). Optional
    fields are ``None`` when absent and left out again; an ``extra`` field keeps the keys the record does
    not know, as read."""

    @classmethod
    def _codec_fields(cls):
        return [f for f in dataclasses.fields(cls) if "codec" in f.metadata]

    @classmethod
    def json_keys(cls) -> tuple[str, ...]:
        """The JSON keys the record reads (``extra`` not counted)."""
        return tuple(f.name for f in cls._codec_fields())

    @classmethod
    def from_json(cls, d: Mapping):
        """The record from its JSON form ``d`` (:class:`RecordError` if ``d`` lacks a required key or a
        value has the wrong type)."""
        if not isinstance(d, Mapping):
            raise RecordError(f"{cls.__name__}: expected a JSON object, got {type(d).__name__}")
        kw = {}
        for f in cls._codec_fields():
            if f.name not in d:
                if f.default is dataclasses.MISSING:
                    raise RecordError(f"{cls.__name__}: missing key {f.name!r}")
                continue
            try:
                kw[f.name] = f.metadata["codec"][0](d[f.name])
            except (TypeError, ValueError) as exc:
                raise RecordError(f"{cls.__name__}.{f.name}: {exc}") from None
        if any(f.name == "extra" for f in dataclasses.fields(cls)):
            known = set(cls.json_keys())
            kw["extra"] = {k: v for k, v in d.items() if k not in known}
        return cls(**kw)

    def to_json(self) -> dict:
        """The JSON form (``jsonable`` values: ±∞ as ``"inf"``/``"-inf"``, NaN as ``None``)."""
        out = {}
        for f in self._codec_fields():
            v = getattr(self, f.name)
            if v is not None:
                out[f.name] = f.metadata["codec"][1](v)
        out.update(getattr(self, "extra", None) or {})
        return out


# --------------------------------------------------------------------------------------------------
# records

@dataclass(frozen=True, kw_only=True)
class Certificate(_Json):
    """The whole-axis certificate of a peak (:func:`experiments.mu_analysis.certified_peak`):
    ``μ(ω) ≤ upper`` for every ω ∈ [0, ∞] when ``complete``; ``bands`` are its rows
    ``(ω_lo, ω_hi, level)``, ``worst_interval`` the band of the maximum."""

    upper: float = _f(NUMBER)
    complete: bool = _f(BOOL)
    status: str | None = _f(STR, optional=True)
    intervals: int | None = _f(INT, optional=True)
    verified: bool | None = _f(BOOL, optional=True)
    worst_interval: tuple | None = _f(NUMBERS, optional=True)
    bands: tuple | None = _f(ROWS, optional=True)
    seconds: float | None = _f(NUMBER, optional=True)
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class BnbPoint(_Json):
    """Branch and bound at one frequency: the bracket ``[lower, upper]``, the solver's status, the nodes
    and seconds it took."""

    omega: float = _f(NUMBER)
    upper: float = _f(NUMBER)
    lower: float = _f(NUMBER)
    status: str = _f(STR)
    nodes: int | None = _f(INT, optional=True)
    seconds: float | None = _f(NUMBER, optional=True)
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class BnbPeak(_Json):
    """The branch and bound at a peak (:func:`experiments.mu_analysis.bnb_peak`): the tightened bracket,
    the gap ``upper/lower − 1`` before and after, ``status`` (``"not needed"``, ``"converged"``,
    ``"budget reached"``), whether every certificate re-checks; ``omega``/``lower_omega`` and ``points``
    where it branched."""

    upper: float = _f(NUMBER)
    lower: float = _f(NUMBER)
    gap_before: float = _f(NUMBER)
    gap: float = _f(NUMBER)
    status: str = _f(STR)
    points: tuple | None = _f(_records(lambda: BnbPoint), optional=True)
    seconds: float | None = _f(NUMBER, optional=True)
    verified: bool = _f(BOOL)
    options: dict | None = _f(OBJECT, optional=True)
    omega: float | None = _f(NUMBER, optional=True)
    lower_omega: float | None = _f(NUMBER, optional=True)
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class FrequencyPeak(_Json):
    """The peak of one frequency-domain result (``np``, ``rs_complex``, ``rs_real``, ``rp``): ``upper``
    bounds μ (σ̄ for ``np``) on the grid, the refined peak and ω = 0, reached at ``omega``; ``lower`` is a
    checked Δ's, at ``lower_omega``; ``certified`` the whole-axis certificate and ``bnb`` the branch and
    bound at the peak, where they ran. ``from_json`` takes the whole result and reads these keys only."""

    upper: float = _f(NUMBER)
    lower: float = _f(NUMBER)
    omega: float = _f(NUMBER)
    lower_omega: float | None = _f(NUMBER, optional=True)
    certified: Certificate | None = _f(_record(lambda: Certificate), optional=True)
    bnb: BnbPeak | None = _f(_record(lambda: BnbPeak), optional=True)

    @classmethod
    def peak_json(cls, result: Mapping) -> dict:
        """The peak keys of a result's JSON form (what ``from_json(result).to_json()`` returns)."""
        return {k: result[k] for k in cls.json_keys() if k in result}

    def summary_entry(self) -> dict:
        """This peak in summary.json (``cases/<case>/controllers/<name>/<analysis>``): finite numbers only
        (∞ → :data:`experiments.common.LARGE`, NaN → that default: 0 for lower bounds and ω), the certified
        bound where one ran and the branch-and-bound bracket where it ran."""
        e = {"upper": finite(self.upper), "lower": finite(self.lower, 0.0), "omega": finite(self.omega, 0.0)}
        if self.certified is not None:  # valid for every ω in [0, ∞] (mubounds.mu_peak)
            e["certified_upper"] = finite(self.certified.upper)
            e["certified_complete"] = bool(self.certified.complete)
        if self.bnb is not None:  # branch and bound at the peak (experiments.mu_analysis.bnb_peak)
            b = self.bnb
            e.update(bnb_upper=finite(b.upper), bnb_lower=finite(b.lower, 0.0), gap=finite(b.gap),
                     gap_before=finite(b.gap_before), bnb_status=b.status, bnb_verified=bool(b.verified))
        return e
