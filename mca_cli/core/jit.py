"""numba for every compiled loop of mca, imported the one way that keeps the CLI's start fast."""

from __future__ import annotations

import sys


class _NoScipy:
    """A meta-path finder that refuses scipy (see `import_numba`)."""

    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ImportError("scipy is not imported with numba here")
        return None


def import_numba():
    """numba, imported without scipy: numba imports scipy.linalg (~0.13 s) only to offer
    np.dot and np.linalg inside compiled code, which none of mca's loops uses. scipy itself
    stays importable afterwards."""
    if "numba" in sys.modules or "scipy" in sys.modules:
        import numba

        return numba
    blocker = _NoScipy()
    sys.meta_path.insert(0, blocker)
    try:
        import numba
        import numba.np.arraymath  # (where numba looks for scipy, at first compile)
    finally:
        sys.meta_path.remove(blocker)
    return numba
