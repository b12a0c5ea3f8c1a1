"""numba for every compiled loop of mca: imported the one way that keeps the CLI's start fast,
each loop compiled for one signature and cached on disk under a stamp of its sources' contents
(docs/performance.md, "Compiling")."""

from __future__ import annotations

import atexit
import hashlib
import os
import subprocess
import sys
from pathlib import Path

_SOURCES: dict[object, tuple[str, ...]] = {}   # a compiled loop's function -> the files it is made of


_REFUSED = ("scipy", "cffi")   # what numba imports for features no loop of mca uses (import_numba)


class _Refuse:
    """A meta-path finder that refuses packages not imported yet (see `import_numba`)."""

    def __init__(self, names: tuple[str, ...]):
        self.names = names

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.names:
            raise ImportError(f"{name} is not imported with numba here")


def import_numba():
    """numba, imported without scipy and cffi: numba imports scipy.linalg (~0.13 s) only to
    offer np.dot and np.linalg inside compiled code, and cffi with its C parser (~0.09 s) only
    to call cffi functions from it, which none of mca's loops does. Both stay importable
    afterwards; one already imported is left to numba."""
    if "numba" in sys.modules:
        import numba

        return numba
    blocker = _Refuse(tuple(n for n in _REFUSED if n not in sys.modules))
    sys.meta_path.insert(0, blocker)
    try:
        import numba
        import numba.core.typing.cffi_utils   # imported by numba's first compile or cache load
        import numba.np.arraymath
    finally:
        sys.meta_path.remove(blocker)
    return numba


def array_type(spec: str):
    """numba's type of one argument, from "in f8 2" (read-only float64, 2-D, C order) or
    "out i8 1" (writable int64, 1-D): inputs are read-only so that read-only arrays (a frozen
    geometry's joints, a drive's columns) and writable ones call the same compiled loop."""
    from numba import types

    role, dtype, ndim = spec.split()
    return types.Array({"f8": types.float64, "i8": types.int64}[dtype], int(ndim), "C",
                       readonly=role == "in")


def compile_loop(py_func, args: tuple[str, ...], sources=(), **options):
    """py_func compiled by numba for the one signature `args` (`array_type` specs, returning
    nothing), cached on disk: loaded, not compiled, by every later process, whichever command
    or algorithm it runs. sources: the other files py_func's compiled code is made of (the
    functions it calls, the constants it reads); an edit of any of them recompiles it.
    Compilation is then disabled: a call of another signature is an error, not a silent
    second compile."""
    numba, sig = _prepare(py_func, args, sources)
    return numba.njit(sig, cache=True, **options)(py_func)


def _prepare(py_func, args: tuple[str, ...], sources):
    """numba and the loop's signature, with its sources registered for `SourceLocator`."""
    numba = import_numba()
    _install_locator()
    _SOURCES[py_func] = (py_func.__code__.co_filename, *sources)
    return numba, numba.types.void(*(array_type(a) for a in args))


def cache_step(step, files: tuple[str, ...]) -> None:
    """A function that numba compiles where a compiled loop calls it (`register_jitable` with
    cache=True), stamped by the contents of `files` (those of its loop: one stamp, one cache
    folder), so that a compile of it in another process (`compile_signature`) is found in the
    cache by the loop's compile."""
    _install_locator()
    _SOURCES[step] = tuple(files)


def compile_signature(step, sig: tuple, **options) -> None:
    """step compiled for the numba argument types `sig` into numba's on-disk cache, as a
    compiled loop's call of it would compile it (no Python wrapper: only compiled code calls
    it); `cache_step` first."""
    numba = import_numba()
    numba.njit(sig, cache=True, no_cpython_wrapper=True, **options)(step)


def surely_uncached(py_func, sources=()) -> bool:
    """True when numba's cache has no index at all for py_func where `SourceLocator` puts it
    (NUMBA_CACHE_DIR's folder of the sources' stamp, or the source folder's __pycache__):
    known without importing numba (~0.3 s), so a first command starts its compile at once.
    False means "maybe": `is_cached` decides (an index may be stale)."""
    code = py_func.__code__
    name = (f"{Path(code.co_filename).stem}.{py_func.__qualname__}-{code.co_firstlineno}"
            f".py{sys.version_info[0]}{sys.version_info[1]}.nbi")
    if Path(".numba_config.yaml").exists():   # numba's settings file may name another cache folder
        return False
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        folder = Path(_stamped_folder(root, _digest((code.co_filename, *sources))))
    else:
        folder = Path(code.co_filename).parent / "__pycache__"
        if not os.access(folder if folder.exists() else folder.parent, os.W_OK):   # numba caches elsewhere
            return False
    return not (folder / name).exists()


def is_cached(py_func, args: tuple[str, ...], sources=(), **options) -> bool:
    """Whether numba's on-disk cache holds py_func for the signature `args` as `compile_loop`
    would load it (its sources unchanged, the same numba and processor): False when
    `compile_loop` would compile it. Reads the cache's index only; True when this numba's
    cache cannot be inspected (then nothing is done differently)."""
    numba, sig = _prepare(py_func, args, sources)
    held = _indexed(numba, py_func, sig, options)
    return True if held is None else held   # not to be told: behave as before


def step_is_cached(step, sig: tuple, **options) -> bool:
    """Whether numba's on-disk cache holds step (`cache_step`) for the numba argument types
    `sig`, its index read and nothing loaded; False if that cannot be told."""
    return bool(_indexed(import_numba(), step, sig, options))


def _indexed(numba, py_func, sig, options) -> bool | None:
    """Whether the cache's index of py_func has `sig`; None for a numba whose cache is not so read."""
    try:
        lazy = numba.njit(cache=True, **options)(py_func)
        cache = lazy._cache
        return cache._index_key(sig, lazy.targetctx.codegen()) in cache._cache_file._load_index()
    except Exception:  # another numba's internals
        return None


_RUNNING: set = set()   # the CompileElsewhere processes not yet waited for or stopped


def stop_elsewhere() -> None:
    """End every compile process still running: a command that ended before it needed what
    they compile (a refused log) leaves none behind, whatever way the process then exits."""
    for proc in list(_RUNNING):
        proc.stop()


class CompileElsewhere:
    """`module.function()` run by a second Python process of the same source tree, to compile
    loops into numba's on-disk cache while this process does other work (docs/performance.md,
    "Compiling"); `wait()` then lets `compile_loop` load them. Ended with this process if it
    still runs (an error, an interrupt)."""

    stopped = False   # ended by stop() before it finished: nothing was compiled

    def __init__(self, module: str, function: str):
        root = str(Path(__file__).resolve().parents[2])
        # os._exit once it has returned: the cache is written, and the interpreter's teardown
        # with numba and LLVM loaded (~0.3 s) is what the first command would wait for
        code = (f"import os, sys; sys.path.insert(0, {root!r}); import {module} as m; m.{function}(); "
                "sys.stdout.flush(); sys.stderr.flush(); os._exit(0)")
        self._proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _RUNNING.add(self)
        atexit.register(self.stop)

    def wait(self) -> bool:
        """Wait for it; True if it succeeded (if not, `compile_loop` compiles here)."""
        ok = self._proc.wait() == 0
        self._forget()
        return ok

    def running(self) -> bool:
        """Whether it has not ended yet."""
        return self._proc.poll() is None

    def stop(self) -> None:
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
            self.stopped = True
        self._forget()

    def _forget(self) -> None:
        _RUNNING.discard(self)
        atexit.unregister(self.stop)


def _digest(files: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for path in files:
        with open(path, "rb") as f:
            h.update(hashlib.sha256(f.read()).digest())
    return h.hexdigest()


def _stamped_folder(root: str, stamp: str) -> str:
    """The cache folder of a loop whose sources have `stamp`, under NUMBA_CACHE_DIR `root`."""
    return os.path.join(root, "mca-" + stamp[:16])


class SourceLocator:
    """numba's cache locator for mca's loops: the stamp is the contents of every source file
    of the loop (numba checks the function's own file only, so an edit of filters.py alone
    would load the kernel compiled before it). With NUMBA_CACHE_DIR set, the folder is named
    by that stamp, not by the file's path, so the source tree and an installed copy of the
    same code (the tests' in-process runs and their `mca` subprocesses) share one compile."""

    def __init__(self, inner, py_func, files: tuple[str, ...]):
        from numba.core import config

        self._inner, self._lineno = inner, py_func.__code__.co_firstlineno
        self._stamp = _digest(files)
        self._path = (_stamped_folder(config.CACHE_DIR, self._stamp) if config.CACHE_DIR
                      else inner.get_cache_path())

    def ensure_cache_path(self):
        os.makedirs(self._path, exist_ok=True)

    def get_cache_path(self):
        return self._path

    def get_source_stamp(self):
        return self._stamp

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        files = _SOURCES.get(py_func)
        if files is None:
            return None
        for other in _cache_impl()._locator_classes:
            inner = None if other is cls else other.from_function(py_func, py_file)
            if inner is not None:
                try:
                    located = cls(inner, py_func, files)
                    located.ensure_cache_path()
                except OSError:
                    return inner
                return located
        return None


def _cache_impl():
    """numba's cache implementation class (renamed in numba 0.60), or None if this numba has
    no list of locators to extend: its own locators (the function's file stamp) are then used."""
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    return impl if isinstance(getattr(impl, "_locator_classes", None), list) else None


def _install_locator() -> None:
    impl = _cache_impl()
    if impl is not None and SourceLocator not in impl._locator_classes:
        impl._locator_classes.insert(0, SourceLocator)
