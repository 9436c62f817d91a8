"""The idealised greedy reference (benchmarks/greedy_reference.py): every robot ends on its own target,
never faster than the bottleneck bound, and the matching discipline avoids the chase's detour."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from greedy_reference import DISCIPLINES, greedy_m2  # noqa: E402

from swarm_bullet.metrics import bottleneck_time  # noqa: E402


@pytest.mark.parametrize("how", DISCIPLINES)
def test_greedy_fill_is_never_below_the_bound(how):
    rng = np.random.default_rng(3)
    Q = np.array([(x, y) for x in range(6) for y in range(5)], float)
    P0 = rng.uniform(-4, 10, size=(len(Q), 2))
    m2 = greedy_m2(Q, P0, how)
    assert m2 < 400                                                         # every robot settled
    assert m2 >= bottleneck_time(P0, Q, 2.0) - 0.1 - 1e-9                   # one step of rounding at most


def test_matching_sends_the_second_robot_straight_to_the_far_target():
    # both robots are nearest to the target at x = 1; the other target lies 6 m the other way
    Q = np.array([[1.0, 0.0], [-6.0, 0.0]])
    P0 = np.array([[0.0, 0.0], [0.5, 0.0]])
    chase, unique = greedy_m2(Q, P0, "chase"), greedy_m2(Q, P0, "unique")
    assert unique == pytest.approx(3.0, abs=0.11)                           # robot 0 flies 6 m at 2 m/s
    assert chase > unique + 0.2                                             # robot 0 first chased x = 1
