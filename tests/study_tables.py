"""A study's results table without its report: what tests of a study's numbers need (drawing
the figures would only show that the report code runs)."""
from sphbench import analyses
from sphbench.study.load import load_study
from sphbench.study.run import build_table, run_cases, select


def study_table(path, cache_dir, only=None):
    """Run (or load from `cache_dir`) the cases of study file `path` (only the series in `only`
    if given) and return its table, every case finished."""
    study = select(load_study(path), only)
    outcomes = run_cases(study.cases, cache_dir, progress=False)
    table = build_table(study, study.cases, outcomes, analyses.get(study.analysis))
    assert (table.status == "ok").all(), table[table.status != "ok"][["series", "message"]]
    return table
