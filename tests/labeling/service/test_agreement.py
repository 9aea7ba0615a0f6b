"""Krippendorff's alpha (ordinal) against examples worked out by hand."""

from __future__ import annotations

import pyarrow as pa
import pytest

from coactive.labeling.service.agreement import label_stats, ordinal_alpha, reliability_matrix


def test_ordinal_alpha_matches_a_hand_computed_example():
    # Two raters, three trajectories: t1 = (1, 1), t2 = (2, 3), t3 = (3, 3).
    # Coincidences: o11 = 2, o23 = o32 = 1, o33 = 2; marginals n1 = 2, n2 = 1, n3 = 3, n = 6.
    # Ordinal distances (Krippendorff): d(c,k) = (sum_{g=c..k} n_g - (n_c + n_k) / 2)^2
    #   d(1,2) = (3 - 1.5)^2 = 2.25,  d(2,3) = (4 - 2)^2 = 4,  d(1,3) = (6 - 2.5)^2 = 12.25
    # (categories 4 and 5 are unused, n4 = n5 = 0, so they add nothing).
    # Observed:  sum o_ck d = 2 * 1 * 4 = 8
    # Expected:  sum n_c n_k d = 2 * (2*1*2.25 + 2*3*12.25 + 1*3*4) = 180
    # alpha = 1 - (n - 1) * 8 / 180 = 1 - 40/180 = 7/9
    alpha = ordinal_alpha(["a", "b", "a", "b", "a", "b"],
                          ["t1", "t1", "t2", "t2", "t3", "t3"],
                          [1, 1, 2, 3, 3, 3])
    assert alpha == pytest.approx(7 / 9, abs=1e-12)


def test_ordinal_alpha_second_hand_example_with_three_raters_and_gaps():
    # Units: u1 rated (1, 2, -) and u2 rated (5, 5, 4); u3 rated once (ignored: not pairable).
    # u1 (m=2): o12 = o21 = 1.  u2 (m=3, weight 1/(m-1) = 1/2 per ordered pair):
    #   pairs (5,5) x2, (5,4) x2, (4,5) x2 -> o55 = 1, o45 = o54 = 1.
    # n1 = 1, n2 = 1, n4 = 1, n5 = 2 (n3 = 0), n = 5.
    # d(1,2) = (2 - 1)^2 = 1; d(4,5) = (3 - 1.5)^2 = 2.25; d(1,4) = (3 - 1)^2 = 4;
    # d(1,5) = (5 - 1.5)^2 = 12.25; d(2,4) = (2 - 1)^2 = 1; d(2,5) = (4 - 1.5)^2 = 6.25
    # Observed: 2 * (1*1 + 1*2.25) = 6.5
    # Expected: 2 * (1*1*1 + 1*1*4 + 1*2*12.25 + 1*1*1 + 1*2*6.25 + 1*2*2.25) = 2 * 47.5 = 95
    # alpha = 1 - (5 - 1) * 6.5 / 95 = 1 - 26/95 = 69/95
    alpha = ordinal_alpha(["a", "b", "a", "b", "c", "a"],
                          ["u1", "u1", "u2", "u2", "u2", "u3"],
                          [1, 2, 5, 5, 4, 3])
    assert alpha == pytest.approx(69 / 95, abs=1e-12)


def test_perfect_agreement_and_undefined_cases():
    assert ordinal_alpha(["a", "b", "a", "b"], ["t1", "t1", "t2", "t2"], [1, 1, 5, 5]) == 1.0
    assert ordinal_alpha(["a", "b"], ["t1", "t2"], [1, 5]) is None  # nothing rated twice
    assert ordinal_alpha(["a", "b"], ["t1", "t1"], [3, 3]) is None  # one value only: 0/0


def test_reliability_matrix_layout():
    m, who, what = reliability_matrix(["b", "a"], ["t2", "t1"], [4, 2])
    assert who == ["a", "b"] and what == ["t1", "t2"]
    assert m[0, 0] == 2 and m[1, 1] == 4 and m[0, 1] != m[0, 1]  # NaN where missing


def test_label_stats_counts_per_labeller_and_source():
    labels = pa.table({
        "labeller": ["a", "b", "a", "b", "sim", "sim"],
        "trajectory_id": ["t1", "t1", "t2", "t2", "t1", "t2"],
        "source": ["human"] * 4 + ["simulated"] * 2,
        "rating": [1, 1, 2, 3, 4, 4],
    })
    fb = pa.table({"labeller": ["a"], "source": ["human"], "kind": ["rerank"]})
    s = label_stats(labels, fb)
    rows = {(r["labeller"], r["source"]): r for r in s["labellers"]}
    assert rows[("a", "human")]["ratings"] == 2 and rows[("a", "human")]["rerank"] == 1
    assert rows[("sim", "simulated")]["mean_rating"] == 4.0
    assert s["sources"]["human"]["ratings"] == 4
    assert s["sources"]["human"]["alpha_ordinal"] == pytest.approx(
        ordinal_alpha(["a", "b", "a", "b"], ["t1", "t1", "t2", "t2"], [1, 1, 2, 3]))
    assert s["sources"]["simulated"]["alpha_ordinal"] is None
