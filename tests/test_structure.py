import numpy as np
import pytest

from mubounds import BlockStructure, MuInputError, as_structure, complex_scalar, full_block, real_scalar
from mubounds.errors import MuTypeError


def test_rows_parse_to_blocks():
    s = as_structure([[-1, 0]] * 9 + [[6, 9]])
    assert len(s) == 10
    assert s.p == 18 and s.m == 15
    assert s.has_real and not s.all_real
    assert s[9].kind == "full" and (s[9].rows, s[9].cols) == (6, 9)
    assert s.z_slice(9) == slice(9, 18) and s.w_slice(9) == slice(9, 15)
    np.testing.assert_array_equal(s.as_rows(), np.array([[-1, 0]] * 9 + [[6, 9]]))


def test_constructors_equal_rows():
    a = as_structure([real_scalar(2), complex_scalar(3), full_block(2, 4)])
    b = as_structure(np.array([[-2, 0], [3, 0], [2, 4]]))
    assert a == b and hash(a) == hash(b)
    assert a.p == 2 + 3 + 4 and a.m == 2 + 3 + 2


def test_one_by_one_full_is_complex_scalar():
    assert as_structure([[1, 1]])[0].kind == "complex"


@pytest.mark.parametrize("rows, words", [
    ([[0, 0]], "size 0"),
    ([[-2, 3]], "real full blocks"),
    ([[2, -1]], "negative"),
    ([], "empty"),
    ([[1.5, 0]], "integers"),
    ([[1, 2, 3]], "two entries"),
])
def test_bad_rows_name_the_problem(rows, words):
    with pytest.raises(MuInputError, match=words):
        as_structure(rows)


def test_shape_mismatch_message():
    s = as_structure([[2, 3]])
    with pytest.raises(MuInputError, match=r"3x2 matrix"):
        s.check_shape((2, 3))


def test_assemble_split_contains():
    s = as_structure([[-2, 0], [1, 0], [2, 3]])
    rng = np.random.default_rng(0)
    full = rng.standard_normal((2, 3)) + 1j * rng.standard_normal((2, 3))
    D = s.assemble([0.5, 0.3 - 0.2j, full])
    assert D.shape == (s.m, s.p)
    assert s.contains(D)
    parts = s.split(D)
    np.testing.assert_allclose(parts[2], full)
    assert not s.contains(s.assemble([0.5j, 0.3, full]))  # a real block with an imaginary δ
    bad = D.copy()
    bad[0, 4] = 1.0
    assert not s.contains(bad)
    np.testing.assert_allclose(s.block_norms(D), [0.5, abs(0.3 - 0.2j), np.linalg.norm(full, 2)])


def test_wrong_types():
    with pytest.raises(MuTypeError):
        BlockStructure([1, 2])
    with pytest.raises(MuTypeError):
        as_structure(3.0)
