r"""Block structures of the uncertainty Δ.

Conventions (the same as MATLAB's ``mussv`` and μ-Tools): ``M`` is p×m and ``Δ = blockdiag(Δ_1, …, Δ_n)``
is m×p, the loop being ``det(I − MΔ)``. A block row of the μ-Tools format means

=============  =====================================================================
``[-r, 0]``    repeated real scalar ``δ I_r``, ``δ ∈ R`` (``[-1, 0]`` is one real scalar)
``[r, 0]``     repeated complex scalar ``δ I_r``, ``δ ∈ C``
``[r, c]``     full complex block ``Δ_i ∈ C^{r×c}`` (``[1, 1]`` is a complex scalar)
=============  =====================================================================

Block ``i`` therefore occupies ``c_i`` rows of ``M`` (its *output* side ``z_i``, which Δ_i reads) and ``r_i``
columns of ``M`` (its *input* side ``w_i``, which Δ_i drives); repeated scalars have ``c_i = r_i``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Iterable, Literal

import numpy as np

from .errors import MuInputError, MuTypeError

__all__ = ["Block", "real_scalar", "complex_scalar", "full_block", "BlockStructure", "as_structure"]

Kind = Literal["real", "complex", "full"]


@dataclass(frozen=True)
class Block:
    """One block of Δ: ``kind`` is ``"real"`` (δI_r, δ real), ``"complex"`` (δI_r, δ complex) or
    ``"full"`` (a full complex ``rows × cols`` matrix)."""

    kind: Kind
    rows: int
    cols: int

    def __post_init__(self):
        if self.kind not in ("real", "complex", "full"):
            raise MuInputError(f"block kind must be 'real', 'complex' or 'full', got {self.kind!r}")
        for name in ("rows", "cols"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise MuInputError(f"block {name} must be a positive integer, got {v!r}")
        if self.kind != "full" and self.rows != self.cols:
            raise MuInputError(f"a repeated {self.kind} scalar block is square, got {self.rows}x{self.cols}")

    @property
    def is_scalar(self) -> bool:
        """True for repeated scalar blocks δI (real or complex)."""
        return self.kind != "full"

    @property
    def is_real(self) -> bool:
        return self.kind == "real"

    def as_row(self) -> list[int]:
        """The μ-Tools row of this block."""
        if self.kind == "real":
            return [-self.rows, 0]
        if self.kind == "complex":
            return [self.rows, 0]
        return [self.rows, self.cols]

    def __str__(self) -> str:
        if self.kind == "full":
            return f"C^{self.rows}x{self.cols}"
        rep = f"I{self.rows}" if self.rows > 1 else ""
        return ("δR" if self.is_real else "δC") + rep


def real_scalar(repeat: int = 1) -> Block:
    """A real scalar block ``δ I_repeat`` with ``δ ∈ R`` (μ-Tools row ``[-repeat, 0]``)."""
    return Block("real", int(repeat), int(repeat))


def complex_scalar(repeat: int = 1) -> Block:
    """A complex scalar block ``δ I_repeat`` with ``δ ∈ C`` (μ-Tools row ``[repeat, 0]``)."""
    return Block("complex", int(repeat), int(repeat))


def full_block(rows: int, cols: int | None = None) -> Block:
    """A full complex block ``Δ_i ∈ C^{rows×cols}`` (μ-Tools row ``[rows, cols]``); square if ``cols`` is None."""
    cols = rows if cols is None else cols
    return Block("full", int(rows), int(cols))


def _block_from_row(row, index: int) -> Block:
    try:
        vals = np.asarray(row, dtype=float).ravel()
    except (TypeError, ValueError):
        raise MuInputError(f"blk row {index} is not numeric: {row!r}") from None
    if vals.size == 1:  # a bare number n means the μ-Tools row [n, 0]
        vals = np.array([vals[0], 0.0])
    if vals.size != 2:
        raise MuInputError(f"blk row {index} must have two entries [r, c], got {row!r}")
    if not np.all(np.isfinite(vals)) or np.any(vals != np.round(vals)):
        raise MuInputError(f"blk row {index} must hold integers, got {row!r}")
    r, c = int(vals[0]), int(vals[1])
    if r == 0:
        raise MuInputError(f"blk row {index} = {row!r}: a block of size 0 is not allowed")
    if r < 0:
        if c != 0:
            raise MuInputError(
                f"blk row {index} = {row!r}: real full blocks are not supported (a real block is [-r, 0])"
            )
        return real_scalar(-r)
    if c < 0:
        raise MuInputError(f"blk row {index} = {row!r}: negative column size")
    if c == 0:
        return complex_scalar(r)
    if r == 1 and c == 1:
        return complex_scalar(1)
    return full_block(r, c)


class BlockStructure:
    """An immutable block structure ``Δ = blockdiag(Δ_1, …, Δ_n)``.

    Build it from μ-Tools rows (``BlockStructure.from_rows([[-1, 0]] * 9 + [[6, 9]])``), from :class:`Block`
    objects (``BlockStructure([real_scalar(), full_block(6, 9)])``), or let :func:`as_structure` accept
    either. ``p``/``m`` are the shape ``M`` must have; ``z_index(i)`` / ``w_index(i)`` are the rows / columns
    of ``M`` that block ``i`` occupies.
    """

    __slots__ = ("blocks", "__dict__")

    def __init__(self, blocks: Iterable[Block]):
        blocks = tuple(blocks)
        if not blocks:
            raise MuInputError("blk: the block structure is empty")
        for b in blocks:
            if not isinstance(b, Block):
                raise MuTypeError(f"BlockStructure takes Block objects, got {type(b).__name__}")
        object.__setattr__(self, "blocks", blocks)

    def __setattr__(self, name, value):
        if name == "blocks":
            raise AttributeError("BlockStructure is immutable")
        object.__setattr__(self, name, value)

    def __reduce__(self):  # pickling (process pools) rebuilds from the blocks
        return (BlockStructure, (self.blocks,))

    @classmethod
    def from_rows(cls, rows) -> "BlockStructure":
        """Parse the μ-Tools row format (any array-like of ``[r, c]`` rows)."""
        if isinstance(rows, np.ndarray) and rows.ndim == 1 and rows.size == 2:
            rows = [rows]
        try:
            rows = list(rows)
        except TypeError:
            raise MuTypeError(f"blk must be a list of [r, c] rows, got {type(rows).__name__}") from None
        if not rows:
            raise MuInputError("blk: the block structure is empty")
        # A flat [r, c] pair is one row, as MATLAB users write it for a single block.
        if len(rows) == 2 and all(np.isscalar(v) for v in rows):
            rows = [rows]
        return cls(_block_from_row(r, i) for i, r in enumerate(rows))

    def as_rows(self) -> np.ndarray:
        """The μ-Tools rows, an n×2 integer array."""
        return np.array([b.as_row() for b in self.blocks], dtype=int)

    # -- sizes and index maps -------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.blocks)

    def __iter__(self):
        return iter(self.blocks)

    def __getitem__(self, i) -> Block:
        return self.blocks[i]

    def __eq__(self, other) -> bool:
        return isinstance(other, BlockStructure) and self.blocks == other.blocks

    def __hash__(self) -> int:
        return hash(self.blocks)

    def __repr__(self) -> str:
        return f"BlockStructure({self.as_rows().tolist()})"

    def __str__(self) -> str:
        return "diag(" + ", ".join(str(b) for b in self.blocks) + ")"

    @cached_property
    def p(self) -> int:
        """Number of rows of M (sum of the blocks' column sizes c_i)."""
        return int(sum(b.cols for b in self.blocks))

    @cached_property
    def m(self) -> int:
        """Number of columns of M (sum of the blocks' row sizes r_i)."""
        return int(sum(b.rows for b in self.blocks))

    @cached_property
    def _z_offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum([b.cols for b in self.blocks])]).astype(int)

    @cached_property
    def _w_offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum([b.rows for b in self.blocks])]).astype(int)

    @cached_property
    def z_block(self) -> np.ndarray:
        """For each row of M, the block that reads it (p,): per-block sums are ``bincount``s over it."""
        return np.repeat(np.arange(len(self.blocks)), [b.cols for b in self.blocks])

    @cached_property
    def w_block(self) -> np.ndarray:
        """For each column of M, the block that drives it (m,)."""
        return np.repeat(np.arange(len(self.blocks)), [b.rows for b in self.blocks])

    def z_slice(self, i: int) -> slice:
        """Rows of M that block i reads (Δ_i's columns)."""
        return slice(int(self._z_offsets[i]), int(self._z_offsets[i + 1]))

    def w_slice(self, i: int) -> slice:
        """Columns of M that block i drives (Δ_i's rows)."""
        return slice(int(self._w_offsets[i]), int(self._w_offsets[i + 1]))

    @property
    def has_real(self) -> bool:
        return any(b.is_real for b in self.blocks)

    @property
    def all_real(self) -> bool:
        return all(b.is_real for b in self.blocks)

    @property
    def complex_only(self) -> bool:
        return not self.has_real

    def complexified(self) -> "BlockStructure":
        """The same structure with every real scalar block made a complex scalar (μ of this is ≥ μ)."""
        return BlockStructure(complex_scalar(b.rows) if b.is_real else b for b in self.blocks)

    def check_shape(self, shape, name: str = "M") -> None:
        """Raise :class:`MuInputError` unless a matrix of ``shape`` (p, m) fits this structure."""
        p, m = int(shape[-2]), int(shape[-1])
        if (p, m) != (self.p, self.m):
            raise MuInputError(
                f"{name} is {p}x{m} but the block structure {self.as_rows().tolist()} needs a "
                f"{self.p}x{self.m} matrix (rows = sum of the blocks' column sizes, "
                f"columns = sum of their row sizes)"
            )

    # -- assembling Δ ---------------------------------------------------------------------------
    def assemble(self, blocks: Iterable[np.ndarray]) -> np.ndarray:
        """The m×p matrix ``Δ = blockdiag(Δ_i)`` from per-block matrices (r_i×c_i each)."""
        delta = np.zeros((self.m, self.p), dtype=complex)
        for i, (b, d) in enumerate(zip(self.blocks, blocks, strict=True)):
            d = np.asarray(d, dtype=complex)
            if d.shape != (b.rows, b.cols):
                d = d * np.eye(b.rows) if d.size == 1 else d
            delta[self.w_slice(i), self.z_slice(i)] = d
        return delta

    def split(self, delta: np.ndarray) -> list[np.ndarray]:
        """The per-block parts Δ_i of an m×p matrix (the inverse of :meth:`assemble`)."""
        return [np.asarray(delta)[self.w_slice(i), self.z_slice(i)] for i in range(len(self.blocks))]

    def contains(self, delta: np.ndarray, tol: float = 1e-9) -> bool:
        """True when ``delta`` (m×p) has this structure: zero off the blocks, scalars times identity, real
        scalars real (all to a relative tolerance)."""
        delta = np.asarray(delta)
        if delta.shape != (self.m, self.p):
            return False
        scale = max(1.0, float(np.max(np.abs(delta), initial=0.0)))
        rebuilt = self.assemble(self.split(delta))
        if np.max(np.abs(delta - rebuilt), initial=0.0) > tol * scale:
            return False
        for b, d in zip(self.blocks, self.split(delta)):
            if b.is_scalar:
                s = d[0, 0]
                if np.max(np.abs(d - s * np.eye(b.rows))) > tol * scale:
                    return False
                if b.is_real and abs(s.imag) > tol * scale:
                    return False
        return True

    def block_norms(self, delta: np.ndarray) -> np.ndarray:
        """σ̄(Δ_i) for every block."""
        return np.array([np.linalg.norm(d, 2) if d.size else 0.0 for d in self.split(delta)])


def as_structure(blk) -> BlockStructure:
    """``blk`` as a :class:`BlockStructure`: it may be one already, a sequence of :class:`Block`, or μ-Tools
    rows (``[-r, 0]`` real scalar, ``[r, 0]`` complex scalar, ``[r, c]`` full block)."""
    if isinstance(blk, BlockStructure):
        return blk
    if isinstance(blk, Block):
        return BlockStructure([blk])
    if isinstance(blk, (list, tuple)) and blk and all(isinstance(b, Block) for b in blk):
        return BlockStructure(blk)
    if blk is None:
        raise MuInputError("blk: a block structure is required")
    return BlockStructure.from_rows(blk)
