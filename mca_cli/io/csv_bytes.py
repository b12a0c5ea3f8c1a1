"""A CSV log's bytes, looked at before they are parsed (io/csv_reader.py): a block's empty lines
dropped at numpy's speed before its fast parse (the exact parser skips them one record at a
time), and what a binary file named as a CSV log is."""

from __future__ import annotations

import numpy as np


def without_empty_lines(raw: bytes) -> tuple[bytes, np.ndarray | None]:
    """The block without its empty lines ("\n" or "\r\n" alone), and the indices of the lines
    kept (None: there were none to drop). The exact parser skips them one record at a time
    (a microsecond each: 4 GiB of blank lines took an hour); here they go at numpy's speed."""
    if b"\n\n" not in raw and b"\n\r\n" not in raw and not raw.startswith((b"\n", b"\r\n")):
        return raw, None   # the usual block: a byte search, no copy
    arr = np.frombuffer(raw, dtype=np.uint8)
    nl = np.flatnonzero(arr == 10)
    length = np.diff(nl, prepend=-1) - 1            # the bytes of each line before its "\n"
    cr = (length == 1) & (arr[np.maximum(nl - 1, 0)] == 13)
    empty = (length == 0) | cr
    if not empty.any():
        return raw, None
    keep = np.ones(arr.size, dtype=bool)
    keep[nl[empty]] = False
    keep[nl[cr] - 1] = False
    kept = np.flatnonzero(~empty)
    if arr.size > nl[-1] + 1:                        # a last line without its "\n"
        kept = np.append(kept, nl.size)
    return arr[keep].tobytes(), kept.astype(np.int64)


def binary_hint(head: bytes) -> str:
    """What a file with NUL bytes that was named as a CSV log looks like, from its first
    bytes: another log format the suffix hides, or UTF-16 text without a byte-order mark
    (ASCII in UTF-16 has a NUL in every other byte)."""
    if head.startswith(b"PAR1"):
        return "; it is a Parquet file (it starts with PAR1): name it .parquet"
    if head.startswith((b"MDF     ", b"UnFinMF ")):
        return "; it is an MDF file (it starts with MDF): name it .mf4"
    pairs = head[: len(head) // 2 * 2]
    if len(pairs) >= 8:
        even, odd = pairs[0::2], pairs[1::2]
        for zeros, other, order in ((odd, even, "le"), (even, odd, "be")):
            if zeros.count(0) >= 0.9 * len(zeros) and other.count(0) == 0:
                return (f"; it looks like UTF-16 text without a byte-order mark (utf-16-{order}): re-save it "
                        f"as UTF-8, or set csv.encoding: utf-16-{order} in a profile")
    return ""
