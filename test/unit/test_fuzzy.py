"""Fuzzy gain scheduler against the paper's Tables 2-3, scikit-fuzzy, and brute-force centroids."""

from __future__ import annotations

import numpy as np
import pytest

from compactor_ros.control.fuzzy import (
    TABLE3,
    FuzzyGainScheduler,
    centroid_exact,
    input_memberships,
    output_membership,
    triangle,
)
from compactor_ros.errors import ModelError

E_MAX = 0.012  # Table 2 [m]
EC_MAX = 0.22  # Table 2 [m/s]

# Table 2, typed from the paper: input centres (ascending NB ... PB) and output centres.
E_CENTRES = {"PB": 0.012, "PS": 0.006, "Z": 0.0, "NS": -0.006, "NB": -0.012}
EC_CENTRES = {"PB": 0.22, "PS": 0.11, "Z": 0.0, "NS": -0.11, "NB": -0.22}
K_VALUES = {"B": 1.0, "MB": 0.8, "M": 0.6, "MS": 0.4, "S": 0.2}

# Table 3 of the paper, typed once here as data (rows e = PB, PS, Z, NS, NB; columns ec = PB, PS, Z, NS, NB).
ORDER = ["PB", "PS", "Z", "NS", "NB"]
PAPER_TABLE3 = {
    "K_p": [
        "MB B  M  MS S".split(),
        "MB M  S  M  MS".split(),
        "M  MS S  MS B".split(),
        "MS M  S  M  MB".split(),
        "S  MS M  MB M".split(),
    ],
    "K_i": [
        "S  S  MB M  S".split(),
        "S  MB M  MS MB".split(),
        "MS M  S  MB M".split(),
        "M  S  MS B  S".split(),
        "M  MS MS S  S".split(),
    ],
    "K_d": [
        "M  MS MS S  B".split(),
        "S  MS S  M  MB".split(),
        "S  S  S  M  B".split(),
        "B  MS B  S  M".split(),
        "MS MB M  MS S".split(),
    ],
}
# The rules written out in the paper's text (§3.2, step 3): number -> (e, ec, K_p, K_i, K_d).
PAPER_RULES = {
    1: ("NB", "NB", "M", "S", "S"),
    2: ("NB", "NS", "MB", "S", "MS"),
    25: ("PB", "PB", "MB", "S", "M"),
}


@pytest.fixture(scope="module")
def fz() -> FuzzyGainScheduler:
    return FuzzyGainScheduler(E_MAX, EC_MAX)


@pytest.fixture(scope="module")
def ref():
    pytest.importorskip("skfuzzy")
    from compactor_ros.control.reference import SkfuzzyReference

    return SkfuzzyReference(PAPER_TABLE3, E_MAX, EC_MAX)


def test_rule_table_equals_table3_cell_by_cell(fz):
    for out, rows in PAPER_TABLE3.items():
        for r, e_set in enumerate(ORDER):
            for c, ec_set in enumerate(ORDER):
                assert fz.consequent(out, e_set, ec_set) == rows[r][c], (out, e_set, ec_set)
                assert TABLE3[out][r][c] == rows[r][c]


@pytest.mark.parametrize("number", sorted(PAPER_RULES))
def test_rules_listed_in_the_paper(fz, number):
    e_set, ec_set, kp, ki, kd = PAPER_RULES[number]
    fired = fz.fired_rules(E_CENTRES[e_set], EC_CENTRES[ec_set])
    assert len(fired) == 1
    r = fired[0]
    assert (r.index, r.e_set, r.ec_set, r.strength) == (number, e_set, ec_set, 1.0)
    assert (r.K_p, r.K_i, r.K_d) == (kp, ki, kd)


def test_gains_at_every_pair_of_set_centres(fz, ref):
    for r, e_set in enumerate(ORDER):
        for c, ec_set in enumerate(ORDER):
            e, ec = E_CENTRES[e_set], EC_CENTRES[ec_set]
            got = fz.gains(e, ec)
            table = tuple(K_VALUES[PAPER_TABLE3[o][r][c]] for o in ("K_p", "K_i", "K_d"))
            np.testing.assert_allclose(got, table, atol=1e-12)
            np.testing.assert_allclose(got, np.array(ref.compute(e, ec), dtype=float), atol=1e-9)


def test_model_md_test_points(fz):
    assert fz.gains(0.0, 0.0) == pytest.approx((0.2, 0.2, 0.2), abs=1e-12)
    assert fz.gains(0.012, 0.22) == pytest.approx((0.8, 0.2, 0.6), abs=1e-12)
    assert [r.index for r in fz.fired_rules(0.0, 0.0)] == [13]


def test_dense_grid_inside_and_outside_the_universe_matches_skfuzzy(fz, ref):
    rng = np.random.default_rng(20231)
    g_e = np.linspace(-1.4 * E_MAX, 1.4 * E_MAX, 29)
    g_ec = np.linspace(-1.4 * EC_MAX, 1.4 * EC_MAX, 29)
    ge, gec = (a.ravel() for a in np.meshgrid(g_e, g_ec))
    e = np.concatenate([ge, rng.uniform(-1.5 * E_MAX, 1.5 * E_MAX, 900)])
    ec = np.concatenate([gec, rng.uniform(-1.5 * EC_MAX, 1.5 * EC_MAX, 900)])
    want = np.array(ref.compute(e, ec), dtype=float)
    got = np.array([fz.gains(a, b) for a, b in zip(e, ec, strict=True)]).T
    err = np.abs(got - want).max(axis=1)
    assert np.all(err < 1e-3), err
    # The fast path is exact; skfuzzy's only error is its 1201-point output grid (O(h^2) ~ 1e-6).
    assert np.all(err < 2e-5), err


def test_centroid_equals_brute_force_integration(fz):
    """Exact closed form vs the centroid of the aggregated set sampled on 240 001 points."""
    y = np.linspace(0.0, 1.2, 240_001)
    rng = np.random.default_rng(7)
    for e, ec in zip(rng.uniform(-0.014, 0.014, 40), rng.uniform(-0.26, 0.26, 40), strict=True):
        got = fz.gains(e, ec)
        for o, name in enumerate(("K_p", "K_i", "K_d")):
            mu = fz.aggregated(e, ec, name, y)
            want = np.trapezoid(mu * y, y) / np.trapezoid(mu, y)
            assert got[o] == pytest.approx(want, abs=1e-8)


def test_centroid_exact_single_and_pair():
    # One set fully on: its centre. One set clipped: still its centre (symmetric trapezoid).
    assert centroid_exact([0, 0, 1.0, 0, 0]) == pytest.approx(0.6)
    assert centroid_exact([0, 0.3, 0, 0, 0]) == pytest.approx(0.4)
    # Two neighbours fully on: the union is symmetric about their midpoint.
    assert centroid_exact([0, 0, 1.0, 1.0, 0]) == pytest.approx(0.7)
    # S at 1 and B at 1 (disjoint, equal areas): the middle.
    assert centroid_exact([1.0, 0, 0, 0, 1.0]) == pytest.approx(0.6)


def test_out_of_range_inputs_saturate_to_end_sets(fz):
    for e, ec in [(0.05, 1.0), (-0.05, -1.0), (0.02, -0.3), (-1.0, 0.05), (0.003, 9.0)]:
        ce = min(max(e, -E_MAX), E_MAX)
        cec = min(max(ec, -EC_MAX), EC_MAX)
        assert fz.gains(e, ec) == fz.gains(ce, cec)
    mu = input_memberships(0.5, E_MAX)
    assert mu == (0.0, 0.0, 0.0, 0.0, 1.0)
    mu = input_memberships(-0.5, E_MAX)
    assert mu == (1.0, 0.0, 0.0, 0.0, 0.0)


def test_memberships_are_the_table2_triangles():
    xs = np.linspace(-0.02, 0.02, 401)
    centres = [-0.012, -0.006, 0.0, 0.006, 0.012]
    for x in xs:
        mu = input_memberships(float(x), E_MAX)
        assert sum(mu) == pytest.approx(1.0)
        xc = min(max(x, -E_MAX), E_MAX)
        for k, c in enumerate(centres):
            lo = centres[max(k - 1, 0)]
            hi = centres[min(k + 1, 4)]
            assert mu[k] == pytest.approx(triangle(float(xc), lo, c, hi), abs=1e-12)
    assert float(output_membership(0.0, 0)) == pytest.approx(0.0, abs=1e-12)
    assert float(output_membership(0.2, 0)) == 1.0
    assert float(output_membership(1.2, 4)) == pytest.approx(0.0, abs=1e-12)
    assert float(output_membership(0.9, 4)) == pytest.approx(0.5)


def test_gain_range_and_python_kernel(fz):
    rng = np.random.default_rng(3)
    for e, ec in zip(rng.uniform(-0.02, 0.02, 300), rng.uniform(-0.4, 0.4, 300), strict=True):
        k = fz.gains(e, ec)
        assert all(0.2 - 1e-12 <= v <= 1.0 + 1e-12 for v in k)
        np.testing.assert_allclose(k, fz.gains_reference_python(e, ec), rtol=0, atol=1e-14)


def test_fired_rule_strengths_are_min_of_memberships(fz):
    e, ec = 0.0021, -0.15  # e: Z 0.65 / PS 0.35; ec: NB 4/11 / NS 7/11
    fired = {(r.e_set, r.ec_set): r.strength for r in fz.fired_rules(e, ec)}
    assert set(fired) == {("Z", "NS"), ("Z", "NB"), ("PS", "NS"), ("PS", "NB")}
    mu_e = {"Z": 1 - 0.0021 / 0.006, "PS": 0.0021 / 0.006}
    mu_ec = {"NS": 1 - (0.15 - 0.11) / 0.11, "NB": (0.15 - 0.11) / 0.11}
    for (a, b), w in fired.items():
        assert w == pytest.approx(min(mu_e[a], mu_ec[b]))


def test_non_finite_input_raises(fz):
    with pytest.raises(ModelError, match="not finite"):
        fz.gains(float("nan"), 0.0)
    with pytest.raises(ModelError, match="not finite"):
        fz.gains(0.0, float("inf"))
    with pytest.raises(ModelError):
        FuzzyGainScheduler(0.0, 0.22)
