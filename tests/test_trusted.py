"""The loop's fast constructor is the public one, bit for bit, and names every bad input as it does."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pursuit._frame import IDENTITY, Frame
from pursuit._pursuers import _all_apart
from pursuit._trusted import trusted_reachable_set
from pursuit.arena import Arena
from pursuit.arena_cells import cell_arena
from pursuit.errors import InvalidConfigurationError
from pursuit.reachable import SafeReachableSet
from setmem import Ellipsoid


def _config(rng, d):
    A = rng.normal(size=(d, d))
    E = Ellipsoid(rng.normal(size=d) * 5, A @ A.T * rng.uniform(0.1, 4.0))
    P = E.center + rng.normal(size=(int(rng.integers(1, 9)), d)) * rng.choice([2.0, 10.0, 40.0])
    return E, P


def _same(S, T):
    assert S.bounded == T.bounded and S.inside.tobytes() == T.inside.tobytes()
    assert S.owners_present.tobytes() == T.owners_present.tobytes()
    assert np.float64(S.measure).tobytes() == np.float64(T.measure).tobytes()
    if S.bounded:
        assert S.flux().tobytes() == T.flux().tobytes()


@pytest.mark.parametrize("seed", range(40))
def test_trusted_set_is_the_public_one_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    d = 2 if seed % 4 else 3
    E, P = _config(rng, d)
    arena = cell_arena(Arena.square(200.0, d), E) if seed % 3 == 0 else None
    S = SafeReachableSet(E, P, arena=arena)
    T = trusted_reachable_set(E, P, arena)
    _same(S, T)
    assert not T.pursuers.flags.writeable and T.pursuers is not P and P.flags.writeable  # caller's array kept


def test_trusted_set_raises_what_the_public_one_raises():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    bad = [
        np.array([[3.0, np.nan], [0.0, 4.0]]),  # non-finite
        np.array([[3.0, 1e308], [1e308, 4.0]]),  # finite, extreme: the scaled frame
        np.zeros((0, 2)),
        np.zeros((2, 3)),
        np.array([[3.0, 0.0], [3.0, 0.0], [-3.0, 1.0]]),  # coincident (the cell's own check)
        [[3.0, 0.0], [0.0, 3.0]],  # a list: the public path
        np.array([[3, 0], [0, 3]]),  # ints
    ]
    for P in bad:
        try:
            expected = SafeReachableSet(E, P)
        except (ValueError, InvalidConfigurationError) as exc:
            with pytest.raises(type(exc), match=str(exc).replace("(", r"\(").replace(")", r"\)")):
                trusted_reachable_set(E, P)
        else:
            _same(expected, trusted_reachable_set(E, P))
    with pytest.raises(ValueError, match="3-D but the estimate is 2-D"):
        trusted_reachable_set(E, np.array([[3.0, 0.0]]), Arena.square(10.0, 3))
    with pytest.raises(TypeError, match=r"setmem\.Ellipsoid"):
        trusted_reachable_set("E", np.array([[3.0, 0.0]]))  # type: ignore[arg-type]


def test_all_apart_uses_numpys_distances_bit_for_bit():
    """At a threshold equal to each numpy distance (where one ulp flips the verdict) both agree."""
    rng = np.random.default_rng(5)
    for t in range(300):
        d = 2 + t % 2
        P = rng.normal(size=(int(rng.integers(2, 9)), d)) * 10.0 ** rng.integers(-3, 4)
        P[1] = P[0] + rng.normal(size=d) * 1e-9  # a close pair too
        i, j = np.triu_indices(P.shape[0], 1)
        gap = np.sqrt(((P[i] - P[j]) ** 2).sum(axis=1))  # check_distinct's formula
        for g in gap:
            for thr in (g, np.nextafter(g, 0.0)):
                assert _all_apart(P.tolist(), float(thr)) == bool(gap.min() > thr)


def test_frame_of_plain_floats_matches_numpy_rule():
    """The identity exactly where size and centre are in [2^-64, 2^64] (numpy's max/sqrt as reference)."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        scale = 2.0 ** rng.uniform(-80, 80)
        E = Ellipsoid(rng.normal(size=2) * scale, np.eye(2) * (scale * rng.uniform(0, 1)) ** 2)
        P = E.center + rng.normal(size=(3, 2)) * scale
        spread = max(float(np.abs(P - E.center).max()), float(np.sqrt(E.eig[0][-1])))
        ordinary = 2.0**-64 <= spread <= 2.0**64 and float(np.abs(E.center).max()) <= 2.0**64
        F = Frame.of(E, P)
        assert (F is IDENTITY) == ordinary
        if not ordinary:
            assert F.exponent == int(np.frexp(spread)[1]) and np.array_equal(F.shift, E.center)


def test_pairs_in_plain_floats_find_the_first_coincidence():
    for N in (2, 5, 10, 11):
        P = np.array([[float(k), float(k * k)] for k in range(N)]) + 10.0
        for a, b in itertools.combinations(range(N), 2):
            Q = P.copy()
            Q[b] = Q[a]
            with pytest.raises(InvalidConfigurationError, match=f"pursuers {a} and {b} coincide"):
                trusted_reachable_set(Ellipsoid.ball([0.0, 0.0], 1.0), Q)
            break
