"""The latched file `mca runin` writes (read back by `config.latched.load_latched`)."""

from __future__ import annotations

from pathlib import Path

import yaml

from mca_cli.io.outputs import staged_file


def write_latched(path: Path, data: dict) -> None:
    """The latched file at `path`, all or nothing: `data` as `config.latched.latched_to_mapping`
    makes it."""
    with staged_file(path) as tmp:
        tmp.write_text("# Latched adaptive factors written by `mca runin`; read with `mca replay --params`.\n"
                       + yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
