"""Development tools the tests use live beside the package, not in it: the synthetic drives in
benchmarks/ and the lap model in sample_drives/ (the reference loop is tests/reference.py)."""

import sys
from pathlib import Path

import pytest

_ROOT = Path(__file__).resolve().parents[1]
for folder in ("benchmarks", "sample_drives"):
    if str(_ROOT / folder) not in sys.path:
        sys.path.insert(0, str(_ROOT / folder))


def pytest_configure(config):
    """The compiled loops, compiled (or loaded from numba's cache) once here, before the test
    workers of `-n` start: each worker and each `mca` subprocess then loads them instead of
    compiling them again side by side (docs/performance.md, "The test suite")."""
    if hasattr(config, "workerinput"):   # a worker: the controller has compiled them
        import signal

        # xdist's workers start with SIGINT ignored, and a child inherits an ignored signal:
        # the Ctrl-C tests (test_interrupt.py) need it delivered, as in a terminal
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        return
    from mca_cli.analysis import report
    from mca_cli.core import engine, mpc_legs

    # on a cold cache the kernel in two compile processes, and the other loops here once the
    # kernel's compile is down to the loop itself, as a first replay does
    engine.start_compiling()
    report.compile_loops()
    mpc_legs.compiled()
    engine.kernel("fast")


# The test files that take longest, longest first (measured with --durations=0 on 2 workers):
# with `--dist loadfile` a file is one unit of work, handed out in collection order, so the long
# ones go first and the short ones fill the other worker's time at the end, rather than one long
# file running alone after everything else (longest-first scheduling). A file not named keeps
# its place after these; a stale order only costs time, never a test.
LONGEST_FIRST = ("test_dask.py", "test_map_derivation.py", "test_map_derivation_platforms.py", "test_tilt_choice.py",
                 "test_reference.py", "test_plots.py", "test_interrupt.py", "test_adaptive_drives.py",
                 "test_hostile.py", "test_omct.py", "test_kernel_steps.py", "test_cli.py", "test_tune.py",
                 "test_streaming.py", "test_bad_input.py", "test_bad_input_fuzz.py", "test_extreme.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))   # stable: a file's own order kept


@pytest.fixture(scope="session")
def test_drives():
    """Drives other than the map derivation's battery, for checking a derived map's limits
    (hexapods.unseen_drives), built once per test worker."""
    from hexapods import unseen_drives

    return unseen_drives(_ROOT)
