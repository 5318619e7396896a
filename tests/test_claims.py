"""The two-measure rule for the paper's claims (sphbench.analyses._claims) and each analysis's
claims table on small synthetic tables and on committed results: a verdict is "holds" or "does
not hold" only when both measures say so."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sphbench.analyses import boundary_noise, convergence, scaling, smoothing_length
from sphbench.analyses._claims import (FAILS, HOLDS, INCONCLUSIVE, claim_row, paper_claims,
                                       verdict_of_tests)

REPORTS = Path(__file__).resolve().parents[1] / "reports"


# ---------------------------------------------------------------- the rule
def test_verdict_of_tests_needs_every_measure_to_agree():
    assert verdict_of_tests({"a": (True, "1.9"), "b": (True, "2.0")})[0] == HOLDS
    assert verdict_of_tests({"a": (False, "0.2"), "b": (False, "0.6")})[0] == FAILS
    v, text = verdict_of_tests({"a": (True, "1.96"), "b": (False, "1.69")})
    assert v == INCONCLUSIVE and "a 1.96 (pass)" in text and "b 1.69 (fail)" in text
    assert verdict_of_tests({"a": (True, "1.9"), "b": (None, "n/a")})[0] == INCONCLUSIVE
    assert verdict_of_tests({"a": (True, "1.9")})[0] == INCONCLUSIVE     # one measure is not two


def test_every_evaluated_claim_lists_two_measures():
    for cid, c in paper_claims().items():
        assert len(c.get("measures", [])) == 2, cid


def test_claim_row_names_each_measure_and_checks_their_count():
    row = claim_row("cost-linear", [(True, "1.01"), (False, "1.20")], sizes=5)
    assert row["claim"].endswith("(§3.4, Fig. 9)") and row["sizes"] == 5
    assert row["measure 1"] == "exponent of time per step: 1.01 (pass)"
    assert row["measure 2"] == "exponent of neighbour pairs per step: 1.20 (fail)"
    assert row["verdict"] == INCONCLUSIVE
    with pytest.raises(ValueError, match="cost-linear"):
        claim_row("cost-linear", [(True, "1.01")])


# ---------------------------------------------------------------- smoothing length
def _piston_table(front_at_integers=0.0):
    """Full-pressure runs at h/s = 1.0 ... 5.0 whose speed errors vanish at integer h/s, peak at
    1.5 and shrink with h; FDTD less accurate than h = s."""
    hs = np.round(np.arange(1.0, 5.01, 0.1), 2)
    err = np.where(np.isclose(hs, np.round(hs)), 0.0, 0.02 / hs)
    err[np.isclose(hs, 1.5)] = -0.15
    front = err.copy()
    front[np.isclose(hs, np.round(hs))] = front_at_integers
    rows = pd.DataFrame({"series": smoothing_length.FULL, "status": "ok", "h_over_s": hs,
                         "wave_speed_rel_error": err, "p_high_rel_error": -err,
                         "front_speed_rel_error": front,
                         "l2_rel_error": 0.06 + np.abs(err), "linf_rel_error": 0.4 + np.abs(err)})
    fdtd = pd.DataFrame([{"series": "fdtd", "status": "ok", "h_over_s": math.nan,
                          "l2_rel_error": 0.12, "linf_rel_error": 0.62}])
    return pd.concat([rows, fdtd], ignore_index=True)


def test_smoothing_length_claims_hold_when_both_measures_say_so():
    cl = smoothing_length.claims(_piston_table())
    assert list(cl.verdict) == [HOLDS] * 5


def test_smoothing_length_integer_claim_inconclusive_when_front_disagrees():
    # the front speed is 5 % off at every integer h/s: no longer a local minimum there
    cl = smoothing_length.claims(_piston_table(front_at_integers=0.05)).set_index("claim")
    row = cl.loc[[c for c in cl.index if "integer multiple" in c][0]]
    assert row.verdict == INCONCLUSIVE
    assert "(pass)" in row["measure 1"] and "local minima (+-0.3): 0 of 5 (fail)" in row["measure 2"]


def test_smoothing_length_claims_from_committed_results():
    t = pd.read_csv(REPORTS / "smoothing-length" / "results.csv")
    cl = smoothing_length.claims(t)
    full = t[(t.series == smoothing_length.FULL) & (t.status == "ok")]
    fd = t[t.series == "fdtd"].iloc[0]
    r1 = full[np.isclose(full.h_over_s, 1.0)].iloc[0]
    tests = [r1.l2_rel_error < fd.l2_rel_error, r1.linf_rel_error < fd.linf_rel_error]
    expected = HOLDS if all(tests) else (FAILS if not any(tests) else INCONCLUSIVE)
    assert cl.verdict.iloc[-1] == expected
    assert f"SPH {r1.l2_rel_error:.4f}, FDTD {fd.l2_rel_error:.4f}" in cl["measure 1"].iloc[-1]


# ---------------------------------------------------------------- boundary noise
def _noise_row(method, treatment, level, growth, cross, cross_growth):
    return {"status": "ok", "dim": 3, "scene": "tube-3d", "method": method,
            "treatment": treatment, "resolution_m": 0.01,
            "plateau_rms@1.00ms": level / 2, "plateau_rms@4.00ms": level,
            "plateau_rms_growth_per_ms": growth,
            "cross_p_rms@1.00ms": cross / 2, "cross_p_rms@4.00ms": cross,
            "cross_p_rms_growth_per_ms": cross_growth}


def test_boundary_noise_claim_per_treatment():
    t = pd.DataFrame([_noise_row("fdtd", "fdtd", 0.06, 0.009, 0.002, -0.0002),
                      _noise_row("sph", "fixed_layers", 0.56, 0.14, 0.29, 0.056),
                      _noise_row("sph", "mirror", 0.14, 0.026, 0.002, 0.0001),
                      _noise_row("sph", "mirror+csph", 0.08, 0.010, 0.0018, 0.0006)])
    cl = boundary_noise.claims(t).set_index("treatment")
    assert cl.verdict.to_dict() == {"fixed_layers": HOLDS, "mirror": INCONCLUSIVE,
                                    "mirror+csph": FAILS}
    assert "0.14 at 4.00 ms (FDTD 0.06), growth 0.026 / ms (FDTD 0.009) (pass)" in \
        cl.loc["mirror", "measure 1"]


def test_boundary_noise_claim_without_fdtd_is_inconclusive():
    t = pd.DataFrame([_noise_row("sph", "fixed_layers", 0.56, 0.14, 0.29, 0.056)])
    assert list(boundary_noise.claims(t).verdict) == [INCONCLUSIVE]


# ---------------------------------------------------------------- convergence
def _convergence_table(errors_by_family):
    rows = []
    for fam, errs in errors_by_family.items():
        for k, e in enumerate(errs):
            rows.append({"status": "ok", "method": "sph", "dim": 3, "family": fam,
                         "resolution_m": 0.08 / 2**k, "rel_l2": e, "dof": 10 * 8**k,
                         "h_over_s": 1.2, "wall_time_s": 1.0})
    return pd.DataFrame(rows)


def test_convergence_claim_from_finest_pair_and_fit_over_all():
    od = convergence.orders(_convergence_table({
        "sph-second": [0.16, 0.04, 0.01, 0.0025],       # order 2 throughout
        "sph-first": [0.16, 0.08, 0.04, 0.02],          # order 1
        "sph-late": [0.30, 0.25, 0.04, 0.01]}))         # 2 only at the finest pair
    cl = convergence.claims(od).set_index("family")
    assert cl.verdict.to_dict() == {"sph-second": HOLDS, "sph-first": FAILS,
                                    "sph-late": INCONCLUSIVE}
    assert cl.loc["sph-late", "measure 1"] == "order at the finest pair: 2.00 (pass)"
    slope = np.polyfit(np.log(0.08 / 2.0**np.arange(4)), np.log([0.30, 0.25, 0.04, 0.01]), 1)[0]
    assert cl.loc["sph-late", "measure 2"] == (
        f"least-squares order over all resolutions: {slope:.2f} (fail)")


def test_convergence_claim_is_about_3d_sph_only():
    od = convergence.orders(_convergence_table({"sph-second": [0.16, 0.04, 0.01]}).assign(dim=2))
    assert convergence.claims(od).empty


# ---------------------------------------------------------------- scaling
def _sizes(time_exponent, pair_exponent):
    n = np.array([17_576, 132_651, 438_976, 1_030_301])
    return pd.DataFrame({"status": "ok", "particles": n, "sph_step_ms": 3e-4 * n**time_exponent,
                         "sph_pairs_per_step": 56.0 * n**pair_exponent})


@pytest.mark.parametrize("time_exp, pair_exp, expected", [(1.0, 1.0, HOLDS),
                                                          (1.2, 1.0, INCONCLUSIVE),
                                                          (1.2, 1.1, FAILS)])
def test_scaling_claim_from_time_and_work(time_exp, pair_exp, expected):
    cl = scaling.claims(_sizes(time_exp, pair_exp), fit_from=132_651)
    assert cl.verdict.iloc[0] == expected and cl.sizes.iloc[0] == 3
    assert f"exponent of time per step: {time_exp:.3f}" in cl["measure 1"].iloc[0]


def test_scaling_claim_from_committed_results():
    t = pd.read_csv(REPORTS / "scaling" / "results.csv")
    big = t[(t.status == "ok") & (t.particles >= 132_651)]
    p_time = np.polyfit(np.log(big.particles), np.log(big.sph_step_ms), 1)[0]
    p_work = np.polyfit(np.log(big.particles), np.log(big.sph_pairs_per_step), 1)[0]
    band = paper_claims()["cost-linear"]["linear_within"]
    tests = [abs(p_time - 1) <= band, abs(p_work - 1) <= band]
    expected = HOLDS if all(tests) else (FAILS if not any(tests) else INCONCLUSIVE)
    cl = scaling.claims(t, fit_from=132_651)
    assert cl.verdict.iloc[0] == expected
    assert f"{p_time:.3f}" in cl["measure 1"].iloc[0] and f"{p_work:.3f}" in cl["measure 2"].iloc[0]


def test_smoothing_length_claims_on_too_few_runs_are_inconclusive():
    t = _piston_table()
    few = t[np.isclose(t.h_over_s, np.round(t.h_over_s)) | (t.series == "fdtd")]
    cl = smoothing_length.claims(few)
    row = cl[cl.claim.str.contains("integer multiple")].iloc[0]
    assert row.verdict == INCONCLUSIVE and "(missing)" in row["measure 1"]
