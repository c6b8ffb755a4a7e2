"""Seam geometry against numpy (written against the survivors of `.ci/mutation systems/seam.py`).

Every Seam here is built inside a test: mutmut credits a test only with the code it runs, and
a module-level Seam is built at collection, outside every test.
"""

from __future__ import annotations

import numpy as np
import pytest
from mlicut.systems.seam import Seam

START = (0.11, -0.23, 0.37)
END = (0.31, 0.05, 0.29)
NORMAL = (0.2, 0.3, 0.9)  # not orthogonal to the seam: the constructor must fix it


def _frame_numpy():
    """(u, w, n, length) by numpy: Gram-Schmidt of the normal against the direction."""
    d = np.subtract(END, START)
    length = float(np.linalg.norm(d))
    u = d / length
    n = np.asarray(NORMAL, float)
    n = n / np.linalg.norm(n)
    n = n - np.dot(n, u) * u
    n = n / np.linalg.norm(n)
    return u, np.cross(n, u), n, length


def test_the_seam_frame_is_the_orthonormalised_frame_of_numpy():
    seam = Seam("diag", START, END, NORMAL, tape_width=0.02)
    u, w, n, length = _frame_numpy()
    np.testing.assert_allclose(seam.u_W, u, rtol=0, atol=1e-15)
    np.testing.assert_allclose(seam.n_W, n, rtol=0, atol=1e-15)
    np.testing.assert_allclose(seam.w_W, w, rtol=0, atol=1e-15)
    assert seam.length == pytest.approx(length, rel=1e-15)
    assert seam.tape_width == 0.02 and seam.name == "diag"
    assert seam.p_WStart == START and seam.p_WEnd == END
    assert all(type(x) is float for x in seam.p_WStart + seam.p_WEnd + seam.n_W)
    R = np.array(seam.R_WS())
    np.testing.assert_allclose(R, np.column_stack([u, w, n]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(R.T @ R, np.eye(3), rtol=0, atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)  # right-handed: w = n × u


def test_integer_points_become_float_tuples_and_the_default_tape_width():
    seam = Seam("ints", [0, 0, 0], [0, 3, 4], [1, 0, 0])
    assert seam.p_WStart == (0.0, 0.0, 0.0) and seam.p_WEnd == (0.0, 3.0, 4.0)
    assert type(seam.p_WEnd[1]) is float and type(seam.p_WStart) is tuple
    assert seam.length == 5.0 and seam.tape_width == 0.025
    assert seam.u_W == (0.0, 0.6, 0.8) and seam.n_W == (1.0, 0.0, 0.0)
    assert seam.w_W == pytest.approx((0.0, -0.8, 0.6), abs=1e-16)  # n × u


@pytest.mark.parametrize(("end", "normal", "what"), [
    ((0.11, -0.23, 0.37), NORMAL, "direction"),  # end == start
    (END, (0.0, 0.0, 0.0), "normal"),
    (END, tuple(np.subtract(END, START)), "normal"),  # normal along the seam: nothing left
])
def test_a_degenerate_seam_is_refused_naming_what(end, normal, what):
    with pytest.raises(ValueError, match=f"seam 'bad' {what} has zero length"):
        Seam("bad", START, end, normal)


def test_a_tiny_but_nonzero_direction_is_accepted():
    """The zero-length test is |v| > 1e-12 m: a 1e-9 m seam is a seam."""
    seam = Seam("tiny", (0.0, 0.0, 0.0), (1e-9, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert seam.u_W == (1.0, 0.0, 0.0) and seam.length == 1e-9
    with pytest.raises(ValueError):
        Seam("tinier", (0.0, 0.0, 0.0), (1e-13, 0.0, 0.0), (0.0, 0.0, 1.0))
    with pytest.raises(ValueError):  # exactly 1e-12 m (sqrt(1e-24) is 1e-12 exactly): refused
        Seam("tie", (0.0, 0.0, 0.0), (1e-12, 0.0, 0.0), (0.0, 0.0, 1.0))


def test_coords_point_and_the_vector_maps_against_numpy():
    seam = Seam("diag", START, END, NORMAL)
    u, w, n, _ = _frame_numpy()
    R = np.column_stack([u, w, n])  # R_WS
    p = np.array([0.4, -0.7, 0.25])
    s_y_z = R.T @ (p - np.array(START))
    np.testing.assert_allclose(seam.coords(tuple(p)), s_y_z, rtol=0, atol=1e-15)
    np.testing.assert_allclose(seam.point(*s_y_z), p, rtol=0, atol=1e-15)
    np.testing.assert_allclose(seam.point(0.05), np.array(START) + 0.05 * u, rtol=0, atol=1e-15)
    np.testing.assert_allclose(seam.point(0.05, 0.01), np.array(START) + 0.05 * u + 0.01 * w,
                               rtol=0, atol=1e-15)
    v = np.array([-1.3, 0.4, 2.2])
    np.testing.assert_allclose(seam.to_seam(tuple(v)), R.T @ v, rtol=0, atol=1e-15)
    np.testing.assert_allclose(seam.to_world(tuple(v)), R @ v, rtol=0, atol=1e-15)
