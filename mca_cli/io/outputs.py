"""All-or-nothing output directories (docs/conventions.md).

Files are written into a staging folder beside `--out` and moved into place only when the
whole command has succeeded, with Ctrl-C held off during the move. A failure or an interrupt
before that leaves `--out` exactly as it was; outputs of an older run that this run does not
write again are removed, so no stale report stands beside new traces.
"""

from __future__ import annotations

import contextvars
import errno
import os
import shutil
import signal
import tempfile
import threading
import uuid
from contextlib import contextmanager
from pathlib import Path

from mca_cli.config.drivelist import OUTPUT_LOGS
from mca_cli.config.inputs import input_at
from mca_cli.errors import InputError

# Every file name a command of this package writes into --out (for removing stale ones).
# The plot formats (--plot-format): what matplotlib's Agg, PDF, PS and SVG backends write,
# by file suffix, listed so that the CLI checks the option without importing matplotlib.
PLOT_FORMATS = ("png", "svg", "svgz", "pdf", "ps", "eps", "jpg", "jpeg", "tif", "tiff", "webp", "gif")
KNOWN_OUTPUTS = OUTPUT_LOGS + (
    "report.json", "report.md", "comparison.json", "comparison.md", "study.json", "study.md", "summary.md",
    "omct.json", "omct.md", "report.html",
) + tuple(f"{name}.{ext}" for name in ("actuators", "actuators_each", "figure5", "specific_force", "omct")
          for ext in PLOT_FORMATS)
# one per drive, written by `mca study`
KNOWN_OUTPUT_PATTERNS = tuple(f"specific_force_*.{ext}" for ext in PLOT_FORMATS)


def beside_name(name: str) -> str:
    """`name` as the recognisable part of a temporary name beside it (a staging folder, a file
    written under a temporary name): cut to NAME_ROOM bytes, so that a name that is near the
    file system's 255-byte limit itself still leaves room for the temporary's own characters."""
    return name.encode("utf-8", "surrogateescape")[:NAME_ROOM].decode("utf-8", "ignore")


NAME_ROOM = 200   # bytes: tempfile adds 8 random characters, mca up to ".staging-" and ".tmp.parquet"


def check_out_dir(out_dir: str | Path, option: str = "--out") -> Path:
    """InputError unless out_dir is an existing directory or can be created as one, and
    holds no input of this run under an output's name (it would be replaced or removed).

    Commands call this before the work so that a bad --out fails at once, not after it."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(str(out_dir), option, "is an existing file (expected a directory for the outputs)")
    if out_dir.is_symlink() and not out_dir.exists():   # dangling, or a loop: the outputs could not go there
        raise InputError(str(out_dir), option, f"is a symbolic link that leads nowhere (-> {os.readlink(out_dir)}); expected a "
                         "directory, or a free name for one")
    _check_parents(out_dir, option)
    if out_dir.is_dir():
        for path in _known_outputs(out_dir):
            refuse_input(path, option)
    return out_dir


def check_out_file(path: str | Path, option: str = "--out") -> Path:
    """InputError unless path can be written as a file (not a directory, parent creatable,
    not an input of this run)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(str(path), option, "is a directory (expected a file name to write)")
    _check_parents(path, option)
    refuse_input(path, option)
    return path


def refuse_input(path: Path, option: str = "--out") -> None:
    """InputError when `path` is a file this run reads (config/inputs.py: by device and inode,
    so through any symlink or hard link): an output never replaces or removes an input."""
    name = input_at(path)
    if name is not None:
        same = "" if os.path.abspath(name) == os.path.abspath(path) else f" (the same file as the input {name})"
        raise InputError(str(path), option, f"is an input of this run{same}: writing the outputs would replace "
                         "or remove it (expected an output location that holds none of the inputs)")


def _known_outputs(folder: Path) -> list[Path]:
    """The files in `folder` named as an output of this package (what a commit replaces or removes)."""
    return [p for p in [folder / name for name in KNOWN_OUTPUTS]
            + [p for pattern in KNOWN_OUTPUT_PATTERNS for p in folder.glob(pattern)] if p.is_file()]


def _check_parents(path: Path, option: str) -> None:
    for anc in path.absolute().parents:
        if anc.exists():
            if not anc.is_dir():
                raise InputError(str(path), option, f"'{anc}' is a file, not a directory (expected a path "
                                 "whose folders are directories)")
            if not os.access(anc, os.W_OK | os.X_OK):
                raise InputError(str(path), option, f"folder '{anc}' is not writable (expected a writable "
                                 "location)")
            return


def _make_parents(folder: Path) -> list[Path]:
    """mkdir -p folder; returns the folders it created, deepest last (for cleaning up)."""
    missing = []
    p = folder.absolute()
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    folder.mkdir(parents=True, exist_ok=True)
    return list(reversed(missing))


def _remove_created(created: list[Path]) -> None:
    for d in reversed(created):
        try:
            d.rmdir()
        except OSError:
            break


class Staging:
    """A staging folder; `path(name)` is where a command writes output `name`."""

    def __init__(self, out_dir: Path):
        self.out_dir = out_dir = check_out_dir(out_dir)
        parent = out_dir.parent
        # inside a batch task (existing_parents_only) a missing parent is not made: it is a
        # folder the batch removed (given up), and tempfile.mkdtemp below fails instead
        self.created = _make_parents(parent) if _MAKE_PARENTS.get() else []
        try:
            self.dir = Path(tempfile.mkdtemp(prefix=f".{beside_name(out_dir.name)}.staging-", dir=parent))
        except BaseException as err:
            _remove_created(self.created)
            if isinstance(err, FileNotFoundError) and parent.is_dir():
                # a folder that exists but makes no folder (/proc, /sys): not "no such file"
                # of a staging name the user never gave
                raise InputError(str(out_dir), "--out", f"cannot be written (no folder can be made in "
                                 f"{parent}); nothing was written ({_EXPECTED_WRITABLE})") from None
            raise
        self.names: list[str] = []
        self.folders: set[Path] = {Path(".")}   # folders of --out whose stale outputs go

    def claim_folder(self, name: str) -> None:
        """Clear stale outputs in this subfolder of --out at commit even if nothing is written
        into it (a batch drive that failed this time)."""
        self.folders.add(Path(name))

    def path(self, name: str) -> Path:
        """Where output `name` is written while staged."""
        if name not in self.names:
            refuse_input(self.out_dir / name)
            self.names.append(name)
        p = self.dir / name
        make_below(self.dir, p.parent)
        return p

    def commit(self) -> None:
        """Move every staged output into place."""
        _deliver_pending_stop()
        check_out_dir(self.out_dir)
        folders = self.folders | {Path(n).parent for n in self.names}
        for name in self.names:
            dest = self.out_dir / name
            if dest.is_dir():
                raise InputError(str(dest), "--out", "an output name is taken by a directory (expected "
                                 "a file or nothing there)")
        for folder in folders:  # checked before anything is removed: all or nothing
            for up in [folder, *folder.parents][:-1]:
                if (self.out_dir / up).exists() and not (self.out_dir / up).is_dir():
                    raise InputError(str(self.out_dir / up), "--out", "an output folder name is taken by "
                                     "a file (expected a folder or nothing there)")
            here = self.out_dir / folder
            if here.is_dir() and not here.is_symlink():
                for path in _known_outputs(here):
                    refuse_input(path)
        for name in self.names:
            refuse_input(self.out_dir / name)
        with _no_interrupt():
            # its parents were made when the staging began: a folder removed since is not made
            # again (a batch task whose batch was given up must not bring its folders back)
            self.out_dir.mkdir(exist_ok=True)
            # in --out and in every folder of it this run writes into (mca batch: one per
            # drive), outputs of an earlier run that this one does not write are removed
            written = set(self.names)
            for folder in sorted(folders):
                here = self.out_dir / folder
                if not here.is_dir() or here.is_symlink():
                    continue
                for path in _known_outputs(here):
                    if (folder / path.name).as_posix() not in written:
                        path.unlink()
            for name in self.names:
                src = self.dir / name
                if src.exists():
                    dest = self.out_dir / name
                    make_below(self.out_dir, dest.parent)
                    os.replace(src, dest)
            remove_tree(self.dir)

    def discard(self) -> None:
        """Remove the staged outputs; nothing of them appears."""
        remove_tree(self.dir)
        _remove_created(self.created)


_MAKE_PARENTS = contextvars.ContextVar("mca_make_parents", default=True)


@contextmanager
def existing_parents_only():
    """Within this block (in this thread), staging never makes the folders above --out: a
    batch task writes only where its batch's folders still exist."""
    token = _MAKE_PARENTS.set(False)
    try:
        yield
    finally:
        _MAKE_PARENTS.reset(token)


def make_below(root: Path, folder: Path) -> None:
    """mkdir -p of folder, a folder inside root, that never makes root itself: once root
    is gone (a staging folder discarded while a batch task still writes), this fails."""
    here = root
    for part in folder.relative_to(root).parts:
        here = here / part
        try:
            here.mkdir()
        except FileExistsError:
            if not here.is_dir():
                raise


def remove_tree(folder: Path) -> None:
    """Remove a staging folder: renamed away first, so that a writer still holding its
    old path (a batch task on another machine) finds nothing there instead of filling a
    folder that is half removed."""
    folder = Path(folder)
    gone = folder.with_name(f"{folder.name}.removing-{uuid.uuid4().hex[:12]}")
    try:
        os.rename(folder, gone)
    except OSError:   # not there (any more), or not movable: removed where it is
        gone = folder
    shutil.rmtree(gone, ignore_errors=True)


@contextmanager
def staged_output(out_dir: str | Path):
    """with staged_output(out) as stage: write to stage.path(name) … → moved in on success."""
    stage = None
    try:
        # Ctrl-C held while the staging folder is made and named: one arriving just after
        # mkdtemp would otherwise leave the folder behind, unnamed; it is delivered here, inside
        # the try, once `stage` can discard the folder
        with _no_interrupt(committing=False):
            stage = Staging(Path(out_dir))
        yield stage
    except BaseException as err:
        if stage is not None:
            stage.discard()
        _raise_unwritable(err, Path(out_dir), stage.dir if stage is not None else None)
        raise
    try:
        stage.commit()
    except BaseException as err:
        stage.discard()
        _raise_unwritable(err, Path(out_dir), stage.dir)
        raise


# what the file system says when an output cannot be written (not a bug of mca, nor of --out's
# name): one line naming the output, as for bad input
_UNWRITABLE = {errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT, errno.EFBIG}


def _raise_unwritable(err: BaseException, out: Path, staging: Path | None) -> None:
    """InputError naming the output (never the staging path) for a disk full, a read-only or
    unwritable folder, a quota or file size limit; nothing, for any other error."""
    if not isinstance(err, OSError) or err.errno not in _UNWRITABLE:
        return
    name = out
    if err.filename and staging is not None:
        try:
            name = out / Path(os.path.abspath(err.filename)).relative_to(os.path.abspath(staging))
        except ValueError:
            name = out.parent if Path(os.path.abspath(err.filename)) == Path(os.path.abspath(out.parent)) else out
    raise InputError(str(name), "--out", f"cannot be written ({err.strerror}); nothing was written "
                     f"({_EXPECTED_WRITABLE})") from None


_EXPECTED_WRITABLE = "expected a writable location with room for the outputs"


@contextmanager
def staged_file(path: str | Path):
    """A single file written under a temporary name in its folder, renamed on success."""
    path = check_out_file(path)
    created = _make_parents(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{beside_name(path.stem)}.", suffix=f".tmp{path.suffix[:16]}",
                                   dir=path.parent)
        os.close(fd)
    except BaseException as err:
        _remove_created(created)
        _raise_unwritable(err, path, None)
        raise
    try:
        yield Path(tmp)
        check_out_file(path)   # the inputs read meanwhile included
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; give the usual permissions
        _deliver_pending_stop()
        with _no_interrupt():
            os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)
        _remove_created(created)
        _raise_unwritable(err, path, None)
        raise


_STOPPED_AFTER_COMMIT = []
_PENDING_STOP: list[int] = []


def note_stop(signum: int) -> None:
    """The CLI's signal handler records each stop signal here before it raises: a raise that
    lands inside a C callback (numba compiling through ctypes) is swallowed there, and the run
    would go on to put its outputs in place."""
    _PENDING_STOP.append(signum)


def clear_stop() -> None:
    """The stop has been handled (the CLI is exiting with its code)."""
    _PENDING_STOP.clear()


def _deliver_pending_stop() -> None:
    """Before anything is moved into place: a stop signal that was swallowed is delivered
    again, now in plain Python, so that the staged outputs are discarded as for any stop."""
    if _PENDING_STOP and threading.current_thread() is threading.main_thread():
        signum = _PENDING_STOP[-1]
        _PENDING_STOP.clear()
        signal.raise_signal(signum)


def stopped_after_commit() -> bool:
    """True (once) when the last stop signal came while outputs were being moved into place,
    i.e. after they were complete."""
    hit = bool(_STOPPED_AFTER_COMMIT)
    _STOPPED_AFTER_COMMIT.clear()
    return hit


@contextmanager
def _no_interrupt(committing: bool = True):
    """Hold SIGINT/SIGTERM while files are moved, so the move is never left half done; a
    signal that came meanwhile is delivered again afterwards, to the handler in place."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received = []
    handlers = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handlers[sig] = signal.signal(sig, lambda s, f: received.append(s))
    try:
        yield
    finally:
        for sig, h in handlers.items():
            signal.signal(sig, h)
        if received:
            if committing:   # the outputs were complete: the stop message says so
                _STOPPED_AFTER_COMMIT.append(received[0])
            signal.raise_signal(received[0])
