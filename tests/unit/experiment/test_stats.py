"""The interval code against hand-computed examples: t quantiles, means, half-widths, paired differences."""

import math

import pytest

from simgrasp.experiment.stats import paired_difference, t_interval, t_quantile


def test_t_quantiles_are_the_two_sided_95_percent_table_values():
    # Student-t table, two-sided 95 % (upper 2.5 % point): dof 1, 2, 3, 9.
    for dof, value in ((1, 12.7062), (2, 4.3027), (3, 3.1824), (9, 2.2622)):
        assert t_quantile(0.95, dof) == pytest.approx(value, abs=1e-4)


def test_interval_of_four_values_by_hand():
    iv = t_interval([1.0, 2.0, 3.0, 4.0])
    sd = math.sqrt((1.5**2 + 0.5**2 + 0.5**2 + 1.5**2) / 3)  # ddof = 1: 1.29099
    assert iv.n == 4 and iv.mean == pytest.approx(2.5)
    assert iv.sd == pytest.approx(sd)
    assert iv.half_width == pytest.approx(3.18245 * sd / 2.0, rel=1e-5)  # 2.05426
    assert (iv.low, iv.high) == pytest.approx((2.5 - 2.05426, 2.5 + 2.05426), abs=1e-4)
    assert iv.text() == "2.50 ± 2.05"


def test_one_seed_has_an_undefined_spread_and_none_has_nothing():
    one = t_interval([7.25, float("nan"), None])  # undefined values are not counted
    assert one.n == 1 and one.mean == 7.25 and one.half_width is None and one.low is None
    assert one.text() == "7.25 (±undef.)" and "± 0" not in one.text()
    empty = t_interval([])
    assert empty.n == 0 and empty.mean is None and empty.text() == "–"


def test_paired_differences_by_hand():
    method = {0: 3.0, 1: 5.0, 2: 4.0, 3: 9.0}
    baseline = {0: 1.0, 1: 2.0, 2: 4.0}  # seed 3 has no baseline: not paired
    pd = paired_difference(method, baseline)
    assert pd.seeds == (0, 1, 2) and pd.differences == (2.0, 3.0, 0.0)
    sd = math.sqrt(((2 - 5 / 3) ** 2 + (3 - 5 / 3) ** 2 + (0 - 5 / 3) ** 2) / 2)  # 1.52753
    assert pd.interval.mean == pytest.approx(5 / 3)
    assert pd.interval.half_width == pytest.approx(4.30265 * sd / math.sqrt(3), rel=1e-5)  # 3.7946
    assert pd.sign == "not resolved"  # the interval (-2.13, 5.46) holds 0
    assert pd.text() == "+1.67 ± 3.79 (not resolved)"


def test_paired_sign_resolves_only_when_the_interval_excludes_zero():
    up = paired_difference({0: 1.0, 1: 1.2, 2: 0.8, 3: 1.1}, {0: 0.0, 1: 0.0, 2: 0.0, 3: 0.0})
    assert up.sign == "+" and up.interval.low > 0
    down = paired_difference({0: 0.0, 1: 0.0, 2: 0.0}, {0: 2.0, 1: 2.1, 2: 1.9})
    assert down.sign == "−" and down.interval.high < 0
    single = paired_difference({0: 3.0}, {0: 1.0})
    assert single.sign == "undefined" and single.text() == "+2.00 (±undef.)"
    nan = paired_difference({0: float("nan"), 1: 2.0}, {0: 1.0, 1: 1.0})
    assert nan.seeds == (1,)
