"""The files a run reads, and reading them with bounds (docs/errors.md).

Two guards every reader shares:

- `open_regular` opens only a regular file, judged before any byte is read and without
  blocking: a device (`/dev/zero`), a FIFO without a writer or a socket is refused at once,
  never read for ever.
- `note_input` records every file a run reads (configs, drive lists, profiles, logs), by
  device and inode, so that the one place outputs are staged (io/outputs.py) can refuse to
  replace or delete any of them: an output never destroys an input, whatever the path, the
  symlink or the hard link that names it. The CLI starts each command with `clear_inputs()`;
  a program that runs several commands through the Python API in one process calls it
  between runs (else a file one run read stays protected in the next).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from mca_cli.errors import InputError

_INPUTS: dict[tuple[int, int], str] = {}   # (st_dev, st_ino) -> the path as given


def _kind(mode: int) -> str | None:
    """What a file that is not a regular file is, for messages (None: a regular file)."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) else "not a regular file"


def open_regular(path: str | Path, expected: str, max_bytes: int | None = None, *, record: bool = True):
    """A binary file object of the regular file at `path`; InputError (naming `path` and what
    was `expected`, e.g. "a YAML file") for a missing or unreadable file, a directory, a device,
    a FIFO or a socket, or a file over `max_bytes`. The file is recorded as an input (not with
    `record` False: a file the run may rewrite, as `regress --update` its baseline)."""
    src = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(src, None, f"file not found (expected an existing {expected})") from None
    except OSError as err:
        raise InputError(src, None, f"cannot be read ({err.strerror or err}; expected a readable "
                         f"{expected})") from None
    kind = _kind(st.st_mode)
    if kind is not None:   # judged before opening: opening a FIFO would wait for a writer
        raise InputError(src, None, f"is {kind} (expected {expected_article(expected)})")
    try:
        # O_NONBLOCK: should the path have become a FIFO since, opening it does not wait
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except OSError as err:
        raise InputError(src, None, f"cannot be read ({err.strerror or err}; expected a readable "
                         f"{expected})") from None
    fh = os.fdopen(fd, "rb")
    st = os.fstat(fd)
    kind = _kind(st.st_mode)
    if kind is None and max_bytes is not None and st.st_size > max_bytes:
        fh.close()
        raise InputError(src, None, f"is {st.st_size / 1e6:.3g} MB, larger than any {expected} "
                         f"(expected at most {max_bytes / 1e6:g} MB)")
    if kind is not None:
        fh.close()
        raise InputError(src, None, f"is {kind} (expected {expected_article(expected)})")
    if hasattr(os, "set_blocking"):
        os.set_blocking(fd, True)
    if record:
        note_input(path, st)
    return fh


def expected_article(expected: str) -> str:
    """'a YAML file', 'an input profile': `expected` with its article ("a readable X" in
    messages takes none)."""
    return expected if expected.split(" ", 1)[0] in ("a", "an") else \
        ("an " if expected[:1].lower() in "aeiou" else "a ") + expected


def read_bounded(path: str | Path, expected: str, max_bytes: int, *, record: bool = True) -> bytes:
    """The bytes of a regular file of at most max_bytes (see open_regular, and its `record`); a
    file that grows past the limit while it is read is refused too, after reading max_bytes + 1
    bytes."""
    with open_regular(path, expected, max_bytes, record=record) as fh:
        raw = fh.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise InputError(str(path), None, f"is larger than any {expected} (expected at most "
                         f"{max_bytes / 1e6:g} MB)")
    return raw


def note_input(path: str | Path, st: os.stat_result | None = None) -> None:
    """Record `path` as read by this run (nothing if it does not exist)."""
    try:
        st = st or os.stat(path)
    except OSError:
        return
    _INPUTS.setdefault((st.st_dev, st.st_ino), str(path))


def input_at(path: str | Path) -> str | None:
    """The input (as it was named) that `path` is, by device and inode: the same file
    through any path, symlink or hard link; None when path is no input of this run."""
    if not _INPUTS:
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    return _INPUTS.get((st.st_dev, st.st_ino))


def clear_inputs() -> None:
    """A new run begins (the CLI, at each command): the inputs of an earlier one are not its."""
    _INPUTS.clear()
