"""The verdict on the paper's 2-D wave-speed claim from the two estimators' speeds per
direction (a table with family, status, resolution_m, field_speed_rel_<dir> and
front_speed_rel_<dir>: pulse_2d_speed's table, or its committed speeds.csv)."""
from __future__ import annotations

import numpy as np

from . import _wave_speed as W
from ._claims import paper_claims, verdict

CLAIM = "pulse-sph-fast"       # references/hahn-negrut-2010-claims.toml: value, tolerance, measures
PAPER_FAMILY, PAPER_SPACING = "sph", 1.875e-3


def paper_row(table):
    """The finished row of SPH at the paper's settings, or None."""
    ok = table.status == "ok" if "status" in table.columns else np.ones(len(table), bool)
    g = table[(table.family == PAPER_FAMILY) & ok
              & np.isclose(table.resolution_m.astype(float), PAPER_SPACING)]
    return None if g.empty else g.iloc[0]


def claim_verdict(table):
    """(verdict, lines) on the paper's +2.92 % for SPH at its settings: per direction from the
    field fit and the front estimator; one verdict only where both directions give it."""
    r = paper_row(table)
    if r is None:
        return "inconclusive", ["- SPH at the paper's settings did not finish."]
    claim = paper_claims()[CLAIM]
    per_dir, lines = {}, []
    for name in W.DIRECTIONS:
        v, text = verdict({"field fit": r[f"field_speed_rel_{name}"],
                           "front": r[f"front_speed_rel_{name}"]},
                          claim["value"], claim["tolerance"], W.AGREEMENT)
        per_dir[name] = v
        lines.append(f"- along the {W.DIRECTION_NAMES[name]}: **{v}** ({text})")
    overall = per_dir["x"] if len(set(per_dir.values())) == 1 else "inconclusive"
    return overall, lines
