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


def test_bootstrap_se_of_a_view_mean_matches_the_analytic_standard_error():
    import numpy as np

    from simgrasp.experiment.stats import bootstrap_se

    values = np.arange(40, dtype=float)  # sd (ddof 0) = 11.543; SE of the mean ≈ 11.543 / √40 = 1.825
    se = bootstrap_se(values, n_boot=20000, rng=np.random.default_rng(1))
    assert se == pytest.approx(np.std(values) / math.sqrt(40), rel=0.03)
    # paired on the same views: a constant shift has no spread at all
    assert bootstrap_se(values + 5.0, paired_with=values) == 0.0
    assert math.isnan(bootstrap_se([3.0]))


def test_power_of_a_paired_t_test_by_hand():
    from simgrasp.experiment.stats import detectable_effect, paired_power, seeds_for_power

    # effect = sd: n = 10 seeds give power 0.803 (noncentral t, dof 9, nc = √10; G*Power's table value)
    assert paired_power(10, 1.0, 1.0) == pytest.approx(0.803, abs=0.002)
    assert seeds_for_power(1.0, 1.0) == 10
    # larger effects need fewer seeds; the detectable effect at n is the inverse of seeds_for_power
    assert seeds_for_power(2.0, 1.0) < 10 and seeds_for_power(0.5, 1.0) > 10
    assert detectable_effect(10, 1.0) == pytest.approx(1.0, abs=0.01)
