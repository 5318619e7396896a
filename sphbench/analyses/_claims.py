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
CLAIMS_RULE = ("Each claim is tested by two independent measures (listed, with their criteria, "
               "in references/hahn-negrut-2010-claims.toml); the verdict is \"holds\" or \"does "
               "not hold\" only when both say so, otherwise \"inconclusive\".")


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


def verdict_of_tests(tests):
    """The verdict on a claim that is a statement, from independent measures
    {name: (passed, number_text)}: "holds" when every measure passes, "does not hold" when every
    one fails, otherwise (they disagree, or one is missing: passed None, or fewer than two)
    "inconclusive". Returns (verdict, text) with every measure and its number named."""
    text = "; ".join(f"{k} {num} ({_outcome(ok)})" for k, (ok, num) in tests.items())
    outcomes = [ok for ok, _ in tests.values()]
    if len(outcomes) < 2 or any(ok is None for ok in outcomes):
        return INCONCLUSIVE, f"{text} (a measure is missing)"
    if all(outcomes):
        return HOLDS, text
    if not any(outcomes):
        return FAILS, text
    return INCONCLUSIVE, f"{text}: the measures disagree"


def _outcome(ok):
    return "missing" if ok is None else ("pass" if ok else "fail")


def claim_label(claim_id):
    """The paper's words with section and figure, e.g. "... (§3.2, Fig. 5)"."""
    c = paper_claims()[claim_id]
    return (f"{c['text']} (§{c['section']}"
            + (f", Fig. {c['figure']})" if "figure" in c else ")"))


def claim_row(claim_id, outcomes, **context):
    """One row of a claims table: the claim's words, `context` columns (e.g. a family), one
    column per measure of the claim file ("name: number (pass/fail)") and the verdict.
    `outcomes` gives (passed, number_text) per measure, in the claim file's order."""
    names = paper_claims()[claim_id]["measures"]
    if len(outcomes) != len(names):
        raise ValueError(f"{CLAIMS.name}: claim {claim_id!r} lists {len(names)} measures, the "
                         f"analysis gave {len(outcomes)}")
    v, _ = verdict_of_tests(dict(zip(names, outcomes)))
    row = {"claim": claim_label(claim_id), **context}
    for k, (name, (ok, num)) in enumerate(zip(names, outcomes), start=1):
        row[f"measure {k}"] = f"{name}: {num} ({_outcome(ok)})"
    row["verdict"] = v
    return row
