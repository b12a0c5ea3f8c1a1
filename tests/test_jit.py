"""The compiled loops: one signature each, so every command and algorithm runs the same compiled
kernel (docs/performance.md), and a cache stamped with the contents of every file the loop is
made of, shared by two copies of the same source."""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest

from mca_cli.core import engine, jit, kernel

LOOP = '''
from helper_consts import GAIN

def scale_into(x, y):
    for i in range(x.shape[0]):
        y[i] = GAIN * x[i]
'''


def _load_copy(folder, name, gain):
    """A module `name` with a loop that reads a constant from a second file, in folder."""
    folder.mkdir()
    (folder / f"{name}.py").write_text(LOOP)
    (folder / "helper_consts.py").write_text(f"GAIN = {gain}\n")
    sys.path.insert(0, str(folder))
    try:
        for mod in (name, "helper_consts"):
            sys.modules.pop(mod, None)
        module = __import__(name)
    finally:
        sys.path.remove(str(folder))
    return module, (str(folder / "helper_consts.py"),)


def test_the_stamp_covers_every_source_and_two_copies_share_a_folder(tmp_path, monkeypatch):
    numba = jit.import_numba()
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", str(tmp_path / "cache"))
    a, a_src = _load_copy(tmp_path / "a", "loop_a", 2.0)
    jit._SOURCES[a.scale_into] = (a.scale_into.__code__.co_filename, *a_src)
    b, b_src = _load_copy(tmp_path / "b", "loop_b", 2.0)   # the same code in another folder
    jit._SOURCES[b.scale_into] = (b.scale_into.__code__.co_filename, *b_src)
    shutil.copy(tmp_path / "a" / "loop_a.py", tmp_path / "b" / "loop_b.py")
    la = jit.SourceLocator.from_function(a.scale_into, a.__file__)
    lb = jit.SourceLocator.from_function(b.scale_into, b.__file__)
    assert isinstance(la, jit.SourceLocator)
    assert la.get_cache_path() == lb.get_cache_path() and la.get_source_stamp() == lb.get_source_stamp()
    assert la.get_cache_path().startswith(str(tmp_path / "cache"))
    # an edit of the constants' file alone makes the loop's cache stale
    (tmp_path / "b" / "helper_consts.py").write_text("GAIN = 3.0\n")
    lb2 = jit.SourceLocator.from_function(b.scale_into, b.__file__)
    assert lb2.get_source_stamp() != la.get_source_stamp() and lb2.get_cache_path() != la.get_cache_path()
    # a function that is not one of mca's loops keeps numba's own locators
    assert jit.SourceLocator.from_function(_load_copy, __file__) is None


def test_a_compiled_loop_has_one_signature_and_refuses_another():
    loop = engine.kernel("fast")
    assert len(loop.signatures) == 1
    setup = pytest.importorskip("mca_cli.config.loaded_setup").load_setup()
    eng = engine.Engine(setup.geometry, setup.washout, setup.map, adaptive=True)
    acc = np.zeros((5, 3))
    acc.flags.writeable = False                  # a drive's read-only columns
    eng.step_block(acc, np.zeros((5, 3)))        # the same compiled loop as writable ones
    eng.step_block(np.zeros((5, 3)), np.zeros((5, 3)))
    assert len(loop.signatures) == 1
    with pytest.raises(TypeError):               # no silent second compile
        loop(*([np.zeros(3, dtype=np.int32)] * len(kernel.ARGS)))


def test_every_command_and_algorithm_runs_the_one_kernel(tmp_path, capsys):
    """replay (adaptive, classical), compare, runin and tune in one process: the compiled
    loops keep their one signature each (a second variant would be a second compile)."""
    from mca_cli.analysis import fidelity, perception
    from mca_cli.cli import main

    drive = tmp_path / "d.csv"
    t = np.arange(0, 5, 0.01)
    rows = "\n".join(f"{x:.2f},{np.sin(x):.4f},{0.3 * np.cos(x):.4f},0,0,0,{0.05 * np.sin(x):.4f}" for x in t)
    drive.write_text("time,ax,ay,az,wx,wy,wz\n" + rows + "\n")
    for argv in (["replay", str(drive), "--out", str(tmp_path / "r"), "--no-plots"],
                 ["replay", str(drive), "--out", str(tmp_path / "c"), "--no-plots", "--algorithm", "classical"],
                 ["compare", str(drive), "--out", str(tmp_path / "cmp"), "--no-plots"],
                 ["runin", str(drive), "--out", str(tmp_path / "l.yaml")],
                 ["tune", str(drive), "--out", str(tmp_path / "w.yaml")]):
        assert main([*argv, "--quiet"]) == 0, capsys.readouterr().err
    for loop in (engine.kernel("fast"), fidelity._compiled_block_sums(), perception._compiled_sosfilt()):
        assert len(loop.signatures) == 1, loop.py_func.__name__


BUILD = '''
from mca_cli.core import jit


def scale_into(x, y):
    for i in range(x.shape[0]):
        y[i] = 2.0 * x[i]


def build():
    return jit.compile_loop(scale_into, ("in f8 1", "out f8 1"))


def wait_long():
    import time

    time.sleep(60)
'''


def test_a_loop_compiled_by_a_second_process_is_loaded_from_the_cache(tmp_path, monkeypatch):
    """is_cached tells a cold cache from a warm one by its index alone, and CompileElsewhere
    fills it from another process (what a first `mca replay` does with the kernel)."""
    numba = jit.import_numba()
    cache = tmp_path / "cache"
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", str(cache))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    (tmp_path / "mod").mkdir()
    (tmp_path / "mod" / "elsewhere_loop.py").write_text(BUILD)
    monkeypatch.syspath_prepend(str(tmp_path / "mod"))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path / "mod"))
    import elsewhere_loop as mod

    assert not jit.is_cached(mod.scale_into, ("in f8 1", "out f8 1"))
    assert jit.surely_uncached(mod.scale_into)   # known without numba: no index where it would be
    assert not cache.exists() or not any(cache.rglob("*.nbi"))
    assert jit.CompileElsewhere("elsewhere_loop", "build").wait()
    assert jit.is_cached(mod.scale_into, ("in f8 1", "out f8 1"))
    assert not jit.surely_uncached(mod.scale_into)
    assert jit.surely_uncached(mod.scale_into, (str(tmp_path / "mod" / "elsewhere_loop.py"),))  # other stamp
    loop = mod.build()                        # loaded, not compiled: the cache's one entry
    assert loop.stats.cache_hits and not loop.stats.cache_misses
    y = np.empty(3)
    loop(np.array([1.0, 2.0, 3.0]), y)
    assert y.tolist() == [2.0, 4.0, 6.0]
    assert not jit.CompileElsewhere("elsewhere_loop", "no_such_function").wait()
    # a command that ends early (a refused log, Ctrl-C) ends the compile process with it
    slow = jit.CompileElsewhere("elsewhere_loop", "wait_long")
    slow.stop()
    assert slow._proc.poll() is not None


def test_the_kernel_loads_without_scipy_or_cffi():
    """numba offers scipy.linalg and cffi inside compiled code, which no loop uses: a process
    that loads the kernel imports neither (jit.import_numba), whatever imports numba first."""
    import subprocess

    code = ("import sys\nfrom mca_cli.core import engine\nengine.kernel('fast')\n"
            "print(sorted(m for m in ('scipy', 'cffi') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_a_refused_log_ends_the_compile_process_its_command_started(tmp_path, monkeypatch):
    """A first replay of a bad log: refused with exit 2, and the process it started to compile
    the kernel is ended with the command (the console script then leaves with os._exit,
    which runs no atexit handler)."""
    from mca_cli.cli import main

    (tmp_path / "mod").mkdir()
    (tmp_path / "mod" / "elsewhere_wait.py").write_text(BUILD)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path / "mod"))
    started = []
    real = jit.CompileElsewhere

    def slow_compile(module, function):   # stands for the kernel's compile (the loop and its steps):
        started.append(real("elsewhere_wait", "wait_long"))   # still running at the error
        return started[-1]

    monkeypatch.setattr(jit, "CompileElsewhere", slow_compile)
    monkeypatch.setattr(jit, "is_cached", lambda *a, **k: False)          # a cold cache
    monkeypatch.setattr(jit, "surely_uncached", lambda *a, **k: True)
    monkeypatch.setattr(engine, "_looked", False)
    monkeypatch.setattr(engine, "_elsewhere", None)
    monkeypatch.setattr(engine, "_steps_elsewhere", None)
    monkeypatch.setattr(engine.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)   # two cores: two processes
    monkeypatch.setattr(engine, "_compiled_kernel", engine._compiled_kernel.__wrapped__)
    monkeypatch.setattr(engine._compiled_kernel, "cache_info", lambda: type("I", (), {"currsize": 0})(),
                        raising=False)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,ax,ay,az,wx,wy,wz\n0,1,2,3,4,5,6\n0.01,1,x,3,4,5,6\n")
    assert main(["replay", str(bad), "--out", str(tmp_path / "out"), "--no-plots"]) == 2
    assert len(started) == 2 and all(p._proc.poll() is not None for p in started)   # the loop's, its steps'
    assert not (tmp_path / "out").exists()
    # the next command of this process neither waits for it nor takes it for a compile that
    # runs: it looks into the cache again (and starts another, here ended the same way)
    assert not engine.compiling()
    assert main(["replay", str(bad), "--out", str(tmp_path / "out2"), "--no-plots"]) == 2
    assert len(started) == 4 and all(p._proc.poll() is not None for p in started) and not engine.compiling()


def test_the_kernels_index_is_found_where_numba_writes_it():
    """surely_uncached names numba's index file as numba does: with the kernel loaded (the
    tests compile it first), its index is found, so a warm command never starts a compile."""
    import mca_cli.core.kernel as K

    engine.kernel("fast")
    assert jit.is_cached(K.run, K.ARGS, K.SOURCES, **K.KERNEL_OPTIONS)
    assert not jit.surely_uncached(K.run, K.SOURCES)
