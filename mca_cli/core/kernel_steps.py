"""The kernel's steps compiled from the other end, beside the loop's compile (docs/performance.md,
"Compiling").

numba compiles each step where the loop first calls it, in the order of the loop's source, one
after the other on one core; the steps are about three quarters of the kernel's compile. On a
first command a second compile process runs `compile_backwards`: it compiles the steps the loop
calls, from the last call back, each for the argument types the loop calls it with (recorded in
`kernel_signatures.py`), into numba's on-disk cache, where the loop's compile finds them
(`kernel.register_steps` caches every step). It stops at the first step found in the cache: the
loop's compile has come that far. The kernel is the same code either way, to the bit: a step is
compiled once, with the loop's options (kernel.STEP_OPTIONS), and LLVM inlines it into the loop
(tests/test_kernel_steps.py).

After a change of the types a step is called with, `python tools/record_kernel_signatures.py`
records kernel_signatures.py again; tests/test_kernel_steps.py fails until then (the steps are
then compiled by the loop's compile alone: as correct, and slower).
"""

from __future__ import annotations

import importlib

_SCALARS = {"f8": "float64", "i8": "int64", "b1": "boolean"}


def numba_type(text: str):
    """numba's type of one argument from its text in kernel_signatures.py: "f8", "i8", "b1";
    "f8*12" (a tuple of 12 float64); "(f8,i8)" (a tuple of those); "in f8 2" (a read-only
    2-D array, jit.array_type)."""
    from numba import types

    from mca_cli.core.jit import array_type

    if text.startswith("("):
        return types.Tuple(tuple(numba_type(t) for t in _items(text[1:-1])))
    if " " in text:
        return array_type(text)
    if "*" in text:
        item, count = text.split("*")
        return types.UniTuple(numba_type(item), int(count))
    return getattr(types, _SCALARS[text])


def type_text(t) -> str:
    """`numba_type` backwards; ValueError for a type it has no text for."""
    from numba import types

    if isinstance(t, types.Array) and t.layout == "C" and t.dtype in (types.float64, types.int64):
        return f"{'out' if t.mutable else 'in'} {type_text(t.dtype)} {t.ndim}"
    if isinstance(t, types.UniTuple):
        return f"{type_text(t.dtype)}*{t.count}"
    if isinstance(t, types.Tuple):
        return "(" + ",".join(type_text(x) for x in t.types) + ")"
    for text, name in _SCALARS.items():
        if t == getattr(types, name):
            return text
    raise ValueError(f"no text for numba type {t}")


def _items(text: str) -> list[str]:
    """The comma-separated items of a tuple's text, nested parentheses kept whole."""
    items, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    return [*items, text[start:]]


def compile_backwards() -> None:
    """The steps the loop calls compiled into numba's cache from the last call back, until one
    is found there already (a second process's work on a first command)."""
    from mca_cli.core import jit
    from mca_cli.core import kernel as K
    from mca_cli.core.kernel_signatures import CALLS

    jit.import_numba()
    K.register_steps()
    for depth, module, name, args in reversed(CALLS):
        if depth != 1:   # compiled with the step that calls it
            continue
        step = getattr(importlib.import_module(module), name)
        sig = tuple(numba_type(a) for a in args)
        if jit.step_is_cached(step, sig):
            return
        jit.compile_signature(step, sig, **K.STEP_OPTIONS)


def record_calls() -> list[tuple[int, str, str, tuple[str, ...]]]:
    """(depth, module, name, argument texts) of every step numba compiles for the kernel, in
    the order it compiles them (depth 1: called by the loop itself), from a compile of the
    kernel in this process, which must find nothing in the cache (a fresh NUMBA_CACHE_DIR)."""
    from numba.core import event

    from mca_cli.core import engine, jit
    from mca_cli.core import kernel as K

    calls, open_calls = [], []
    steps = {id(fn) for fn in K.HELPERS}

    class Calls(event.Listener):
        def on_start(self, ev):
            fn = getattr(ev.data.get("dispatcher"), "py_func", None)
            open_calls.append(fn)
            if id(fn) in steps:
                depth = sum(1 for f in open_calls if f is not None and (id(f) in steps or f is K.run)) - 1
                calls.append((depth, fn.__module__, fn.__name__, tuple(type_text(t) for t in ev.data["args"])))

        def on_end(self, ev):
            open_calls.pop()

    jit.import_numba()
    listener = Calls()
    event.register("numba:compile", listener)
    try:
        engine._compiled_kernel()
    finally:
        event.unregister("numba:compile", listener)
    return calls
