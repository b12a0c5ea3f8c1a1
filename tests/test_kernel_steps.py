"""The kernel's steps compiled by a second process from the loop's other end (core/kernel_steps.py):
the recorded signatures are the ones the loop calls, and the kernel compiled that way computes
to the bit what the kernel compiled by the loop's compile alone computes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mca_cli.core import engine, jit, kernel_steps
from mca_cli.core.kernel_signatures import CALLS

ROOT = Path(__file__).resolve().parents[1]

# One process with an empty cache: the kernel compiled ("alone": recording what numba compiles
# for it; "backwards": after the steps' compile process of a first command has run, across
# processes as in a command), the names numba compiled for the loop, the loop's LLVM IR and a
# drive's outputs hashed, and what a second compile_backwards then compiles (nothing: it stops at
# the first step in the cache).
RUN = '''
import hashlib, json, re, sys
import numpy as np
from numba.core import event
from mca_cli.config.loaded_setup import load_setup
from mca_cli.core import engine, jit, kernel_steps
from mca_cli.core.engine import Engine, run_drive

names = []
class Compiles(event.Listener):
    def on_start(self, ev):
        names.append(getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__name__", "?"))
    def on_end(self, ev):
        pass

record = None
if sys.argv[1] == "alone":
    record = kernel_steps.record_calls()
    loop_names = [c[2] for c in record]
else:
    assert jit.CompileElsewhere(*engine.STEPS_ELSEWHERE).wait()
    listener = Compiles()
    event.register("numba:compile", listener)
    engine._compiled_kernel()
    loop_names, names[:] = [n for n in names if n != "run"], []
kernel = engine._compiled_kernel()
# the IR with numba's per-process counters in its symbol names taken out
ir = re.sub(r"B[0-9]+v[0-9]+B", "BvB", kernel.inspect_llvm(kernel.signatures[0]))
ir = re.sub(r"\\[[0-9]+ x i8\\]", "[n x i8]", ir)
listener = Compiles()
event.register("numba:compile", listener)
kernel_steps.compile_backwards()
again = list(names)

setup = load_setup()
rate = setup.washout.rate_hz
t = np.arange(int(60 * rate)) / rate
hard = (t > 5) & (t < 25)   # 20 s of hard driving in every axis, then calm: the factor falls and comes back
acc = np.stack([7 * np.sin(1.3 * t), 6 * np.sin(0.9 * t + 1), 3 * np.sin(2.1 * t)], axis=1) * hard[:, None]
om = np.stack([0.3 * np.sin(1.7 * t), 0.3 * np.sin(1.1 * t), 0.6 * np.sin(0.7 * t)], axis=1) * hard[:, None]
b = run_drive(Engine(setup.geometry, setup.washout, setup.map, adaptive=True), t, acc, om).block
h = hashlib.sha256()
for field in ("pose", "lengths_m", "velocities_mps", "scale", "filter_factor", "critical", "sim_f_mps2", "sim_w_radps"):
    h.update(np.ascontiguousarray(getattr(b, field)).tobytes())
print(json.dumps({"steps": loop_names, "record": record, "again": again, "hash": h.hexdigest(),
                  "ir": hashlib.sha256(ir.encode()).hexdigest(),
                  "lowest": float(b.scale.min()), "rises": int(np.sum(np.diff(b.scale) > 0))}))
'''


def _compile_in_fresh_cache(tmp_path: Path, how: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / f"cache-{how}"),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", RUN, how], env=env, capture_output=True, text=True,
                         check=True, cwd=tmp_path)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_kernel_compiled_from_both_ends_is_the_kernel_compiled_alone(tmp_path):
    """A fresh compile records exactly kernel_signatures.py (the record is current). With the
    steps compiled first by the steps' compile process, the loop's compile finds every one of
    them in the cache and compiles only the loop; the loop's LLVM IR and what the kernel
    computes on a drive that lowers the factor and gives it back are those of the kernel
    compiled alone, to the bit. A second compile_backwards compiles nothing."""
    alone = _compile_in_fresh_cache(tmp_path, "alone")
    both = _compile_in_fresh_cache(tmp_path, "backwards")
    assert [tuple(c[:3]) + (tuple(c[3]),) for c in alone["record"]] == list(CALLS), (
        "record core/kernel_signatures.py again: python tools/record_kernel_signatures.py")
    assert both["steps"] == []
    assert both["again"] == [] and alone["again"] == []
    assert alone["lowest"] < 0.9 and alone["rises"] > 0   # the high-level unit lowered and gave back
    assert both["ir"] == alone["ir"]
    assert both["hash"] == alone["hash"]


def test_the_steps_process_is_ended_once_the_kernel_is_compiled(monkeypatch):
    """wait_for_steps waits while both compile processes run, and ends the steps' process once
    the kernel's compile has ended (what is left of the steps is not needed)."""
    class Proc:
        def __init__(self, polls_running):
            self.polls, self.stopped_here = polls_running, False

        def running(self):
            self.polls -= 1
            return self.polls >= 0 and not self.stopped_here

        def stop(self):
            self.stopped_here = True

    kernel_proc, steps_proc = Proc(3), Proc(100)
    monkeypatch.setattr(engine, "_elsewhere", kernel_proc)
    monkeypatch.setattr(engine, "_steps_elsewhere", steps_proc)
    engine.wait_for_steps()
    assert steps_proc.stopped_here and kernel_proc.polls < 0
    finished = Proc(0)   # the steps' process has ended on its own: nothing to stop
    monkeypatch.setattr(engine, "_steps_elsewhere", finished)
    engine.wait_for_steps()
    assert not finished.stopped_here
    monkeypatch.setattr(engine, "_steps_elsewhere", None)   # none started (one core)
    engine.wait_for_steps()


def test_no_steps_process_on_one_core_or_without_a_process(monkeypatch):
    """On one core the steps' process would only take the core from the kernel's compile; a
    process that cannot be started leaves the kernel's compile to compile every step."""
    monkeypatch.setattr(engine.os, "sched_getaffinity", lambda pid: {0}, raising=False)
    monkeypatch.setattr(jit, "CompileElsewhere", lambda *a: pytest.fail("started on one core"))
    assert engine._start_steps_elsewhere() is None
    monkeypatch.setattr(engine.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)

    def no_process(*a):
        raise BlockingIOError("Resource temporarily unavailable")

    monkeypatch.setattr(jit, "CompileElsewhere", no_process)
    assert engine._start_steps_elsewhere() is None


def test_every_recorded_type_reads_back_as_written():
    """kernel_signatures.py's texts are numba types and back (kernel_steps.numba_type, type_text)."""
    from numba import types

    for _, _, _, args in CALLS:
        for text in args:
            assert kernel_steps.type_text(kernel_steps.numba_type(text)) == text
    nested = types.Tuple((types.float64, types.UniTuple(types.int64, 2), types.boolean))
    assert kernel_steps.type_text(nested) == "(f8,i8*2,b1)"
    assert kernel_steps.numba_type("(f8,i8*2,b1)") == nested
    assert kernel_steps.numba_type("in f8 2") == types.Array(types.float64, 2, "C", readonly=True)
    with pytest.raises(ValueError, match="complex128"):
        kernel_steps.type_text(types.complex128)


def test_the_record_lists_each_step_the_loop_calls_once():
    """Depth 1 are the loop's own calls; a step compiled once per signature appears once."""
    from mca_cli.core import kernel

    helpers = {fn.__name__ for fn in kernel.HELPERS}
    assert all(name in helpers for _, _, name, _ in CALLS)
    assert len({(m, n, a) for _, m, n, a in CALLS}) == len(CALLS)
    assert [c[0] for c in CALLS][0] == 1 and min(c[0] for c in CALLS) == 1
