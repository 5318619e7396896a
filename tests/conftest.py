"""Session settings for the suite. Under pytest-xdist (the default, see pyproject.toml) each
worker gets its share of the cores for numba's threads: every worker using every core would
oversubscribe them."""
import os


def pytest_configure(config):
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT") or 0)
    if workers > 1:
        import numba
        numba.set_num_threads(max(1, numba.config.NUMBA_NUM_THREADS // workers))


# The longest files first, so that a worker does not start one of them when the others are
# nearly done (xdist hands out whole files in collection order).
LONG_FILES = ("test_regression_noise.py", "test_pypde_numba.py", "test_convergence.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FILES)))
