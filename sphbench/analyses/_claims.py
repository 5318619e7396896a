"""The paper's claims (references/hahn-negrut-2010-claims.toml): their words, section and
figure, by id, for the analyses that test them."""
from __future__ import annotations

import functools
import tomllib
from pathlib import Path

CLAIMS = Path(__file__).resolve().parents[2] / "references" / "hahn-negrut-2010-claims.toml"


@functools.lru_cache(maxsize=None)
def paper_claims():
    return {c["id"]: c for c in tomllib.loads(CLAIMS.read_text())["claim"]}
