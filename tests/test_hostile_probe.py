"""Hostile input found by a probe written from the user docs: values YAML resolves but cannot build.

The rules of tests/test_hostile.py, whose helpers are reused: bad input is
exit 2 with one line, with no traceback and no ``internal error``, and
nothing changes.  Each found case is reproduced exactly, then generalised
with hypothesis.
"""

from __future__ import annotations

from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from tests.test_hostile import HYPOTHESIS, SCENARIO, box, refused

__all__ = ["box"]  # the fixture, imported for the tests below


def scenario_with_seed(box: Path, seed: str) -> None:
    (box / "s.yaml").write_text(SCENARIO + f"seed: {seed}\n")


def test_an_integer_longer_than_python_reads_is_one_input_error(box):
    scenario_with_seed(box, "9" * 5000)
    err = refused(box, "validate", "s.yaml")
    assert err.startswith("s.yaml:") and "cannot read this value" in err
    assert "4300 digits" in err and "set_int_max_str_digits" not in err


def test_a_date_that_does_not_exist_is_one_input_error(box):
    scenario_with_seed(box, "2001-13-45")
    assert "month must be in 1..12" in refused(box, "validate", "s.yaml")


def test_a_long_integer_in_a_set_option_is_placed_at_the_option(box):
    err = refused(box, "validate", "s.yaml", "--set", "seed=" + "9" * 5000)
    assert err.startswith("--set:1:6: seed: cannot read this value")


def test_a_set_key_of_500_levels_is_one_input_error(box):
    err = refused(box, "validate", "s.yaml", "--set", ".".join(["a"] * 500) + "=1")
    assert err.startswith("--set:1:1: ") and "a key of 500 levels" in err


def test_a_sweep_factor_key_of_500_levels_is_one_input_error(box):
    key = ".".join(["a"] * 500)
    (box / "w.yaml").write_text(
        f"scenario: s.yaml\nreplications: 1\nseed: 1\nfactors:\n  {key}: [1, 2]\n"
    )
    err = refused(box, "sweep", "w.yaml", "--out", "sw", "--jobs", "1")
    assert err.startswith("w.yaml:5:3: ") and "a key of 500 levels" in err


@HYPOTHESIS
@given(levels=st.integers(33, 2000))
def test_any_set_key_deeper_than_the_limit_is_refused(box, levels):
    err = refused(box, "validate", "s.yaml", "--set", ".".join(["simulation"] * levels) + "=1")
    assert f"a key of {levels} levels" in err


@HYPOTHESIS
@given(
    value=st.one_of(
        st.integers(4301, 20_000).map(lambda n: "1" * n),
        st.tuples(st.integers(1000, 9999), st.integers(0, 99), st.integers(0, 99))
        .filter(lambda d: not (1 <= d[1] <= 12 and 1 <= d[2] <= 31))
        .map(lambda d: f"{d[0]}-{d[1]:02d}-{d[2]:02d}"),
    )
)
def test_any_unbuildable_scalar_is_one_input_error(box, value):
    scenario_with_seed(box, value)
    assert "s.yaml:" in refused(box, "validate", "s.yaml")
