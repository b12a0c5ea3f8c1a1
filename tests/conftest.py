"""Development tools the tests use live beside the package, not in it: the synthetic drives in
benchmarks/ and the lap model in sample_drives/ (the reference loop is tests/reference.py)."""

import sys
from pathlib import Path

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
