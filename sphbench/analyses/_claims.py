"""The paper's claims (references/hahn-negrut-2010-claims.toml): their words, section and
figure, by id, for the analyses that test them."""
from __future__ import annotations

import functools
import math
import tomllib
from pathlib import Path

CLAIMS = Path(__file__).resolve().parents[2] / "references" / "hahn-negrut-2010-claims.toml"


@functools.lru_cache(maxsize=None)
def paper_claims():
    return {c["id"]: c for c in tomllib.loads(CLAIMS.read_text())["claim"]}


HOLDS, FAILS, INCONCLUSIVE = "holds", "does not hold", "inconclusive"


def verdict(measures, claimed, tolerance, agreement):
    """The verdict on a claimed value from two (or more) independent measures {name: value}:
    "holds" when every measure is within `tolerance` of `claimed`, "does not hold" when every
    one is outside it, and the measures agree among themselves to `agreement`; otherwise (they
    disagree, straddle the claim, or one is missing) "inconclusive". Returns (verdict, text)
    with every measure named."""
    vals = {k: float(v) for k, v in measures.items()}
    text = ", ".join(f"{k} {v:+.2%}" for k, v in vals.items())
    finite = [v for v in vals.values() if math.isfinite(v)]
    if len(finite) < 2 or len(finite) < len(vals):
        return INCONCLUSIVE, f"{text} (a measure is missing)"
    spread = max(finite) - min(finite)
    if spread > agreement:
        return INCONCLUSIVE, f"{text}: the measures differ by {spread:.2%} (> {agreement:.2%})"
    inside = [abs(v - claimed) <= tolerance for v in finite]
    if all(inside):
        return HOLDS, f"{text}: all within {tolerance:.2%} of the claimed {claimed:+.2%}"
    if not any(inside):
        return FAILS, f"{text}: all farther than {tolerance:.2%} from the claimed {claimed:+.2%}"
    return INCONCLUSIVE, f"{text}: they straddle the {tolerance:.2%} band around {claimed:+.2%}"
