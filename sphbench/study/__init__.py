"""Studies: one scene (or several), several methods, a sweep; every case cached, then a report.

    load.py    study files -> Study, Series and checked, keyed Cases (sweeps, [defaults])
    cache.py   case keys, the hash of the code a run executes, committing a run directory
    run.py     running the cases, the results table, the analysis' report
    kinds.py   study kinds other than the case study ([benchmark] tables), found by name
"""
