import itertools

import pytest

from workshop_sim.planning.rho import SCHEDULES, rho_schedule, rho_values

K = 140


@pytest.mark.parametrize(
    ("name", "first", "last"),
    [("constant", 0.4, 0.4), ("falling", 0.9, 0.1), ("literal", 0.0, 0.8), ("rising", 0.1, 0.9)],
)
def test_schedule_end_points(name, first, last):
    schedule = rho_schedule(name, rho=0.4, rho_max=0.9, rho_min=0.1)
    assert schedule(0, K) == pytest.approx(first)
    assert schedule(K, K) == pytest.approx(last)


def test_falling_is_monotone_and_fastest_early():
    values = rho_values(rho_schedule("falling"), K)
    steps = [a - b for a, b in itertools.pairwise(values)]
    assert all(s > 0 for s in steps)
    assert steps[0] > steps[-1]
    assert values[-1] == pytest.approx(0.1)


def test_rho_values_cover_iterations_one_to_k():
    values = rho_values(rho_schedule("rising", rho_max=0.5, rho_min=0.2), 4)
    assert len(values) == 4
    assert values[-1] == pytest.approx(0.5)
    assert values[0] > 0.2


def test_literal_and_falling_mirror_each_other():
    falling, literal = rho_schedule("falling"), rho_schedule("literal")
    for t in range(K + 1):
        assert falling(t, K) + literal(t, K) == pytest.approx(0.9)


def test_bad_names_and_rates_are_rejected():
    assert SCHEDULES == ("constant", "falling", "literal", "rising")
    with pytest.raises(ValueError, match="unknown rho schedule"):
        rho_schedule("sideways")
    with pytest.raises(ValueError, match="rho_max"):
        rho_schedule("falling", rho_max=1.5)
