"""Session settings for the suite. Under pytest-xdist (the default, see pyproject.toml) each
worker gets its share of the cores for numba's threads: every worker using every core would
oversubscribe them."""
import os


def pytest_configure(config):
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT") or 0)
    if workers > 1:
        import numba
        numba.set_num_threads(max(1, numba.config.NUMBA_NUM_THREADS // workers))
