"""Property-based bad input (hypothesis): whatever the bytes of a drive log or a config file,
`mca` exits 0 or 2 — never a traceback or an internal error — and on exit 2 writes nothing.

Most examples run in-process through mca_cli.cli.main (fast); a few through the real command.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from commandline import mca_command
from mca_cli.config import defaults
from mca_cli.cli import main

HEADER = "time,ax,ay,az,wx,wy,wz"
GOOD_ROWS = [f"{k * 0.01:.2f},{0.3 * np.sin(0.05 * k):.4f},0.2,0.0,0.0,0.0,0.01" for k in range(150)]
GOOD = HEADER + "\n" + "\n".join(GOOD_ROWS) + "\n"
FUZZ = settings(max_examples=int(os.environ.get("MCA_FUZZ_EXAMPLES", "30")), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                         HealthCheck.too_slow])


def listing(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))}


def _clean(folder: Path) -> None:
    for p in sorted(folder.rglob("*"), reverse=True):
        p.rmdir() if p.is_dir() else p.unlink()


def run_in_process(folder: Path, files: dict[str, bytes], argv: list[str], capsys) -> tuple[int, str]:
    _clean(folder)
    for name, data in files.items():
        (folder / name).write_bytes(data)
    before = listing(folder)
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        capsys.readouterr()
        rc = main([*argv, "--out", "out", "--quiet", "--no-plots"])
        err = capsys.readouterr().err
    finally:
        os.chdir(cwd)
    assert rc in (0, 2), (rc, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if rc == 2:
        assert err.startswith("mca") and err.count("\n") == 1, err
        assert listing(folder) == before, "files written on exit 2"
    else:
        assert any((folder / "out").iterdir())
    return rc, err


# --- drive logs ------------------------------------------------------------------------------

cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    st.sampled_from(["", " ", "nan", "NaN", "inf", "-inf", "1e400", "0x10", "1,5", '"', "'", "\t", "ä", "1e-400",
                     "--1", "1.2.3", "null", "\x00"]),
    st.text(max_size=6),
)


@st.composite
def mangled_csv(draw) -> bytes:
    lines = [HEADER] + list(GOOD_ROWS)
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["cell", "delete", "duplicate", "swap", "header", "truncate", "insert",
                                     "delimiter"]))
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "cell":
            fields = lines[i].split(",")
            j = draw(st.integers(0, len(fields) - 1))
            fields[j] = draw(cells)
            lines[i] = ",".join(fields)
        elif kind == "delete" and len(lines) > 1:
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "swap" and i + 1 < len(lines):
            lines[i], lines[i + 1] = lines[i + 1], lines[i]
        elif kind == "header":
            lines[0] = draw(st.sampled_from([HEADER.replace("wz", "wz,wz"), HEADER.replace("ax", "Ax"),
                                             HEADER.upper(), "", HEADER + ",", "\ufeff" + HEADER, HEADER[:-3]]))
        elif kind == "truncate":
            lines = lines[: i + 1]
            lines[-1] = lines[-1][: draw(st.integers(0, len(lines[-1])))]
        elif kind == "insert":
            lines.insert(i, draw(st.text(max_size=30)))
        elif kind == "delimiter":
            lines = [ln.replace(",", draw(st.sampled_from([";", "\t", " ", "|"]))) for ln in lines]
    newline = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    text = newline.join(lines) + draw(st.sampled_from(["", newline]))
    encoding = draw(st.sampled_from(["utf-8", "utf-8", "utf-8", "latin-1", "utf-16", "utf-8-sig"]))
    return text.encode(encoding, errors="replace")


@FUZZ
@given(data=mangled_csv())
def test_mangled_drive_logs(tmp_path, capsys, data):
    run_in_process(tmp_path, {"d.csv": data}, ["replay", "d.csv"], capsys)


@FUZZ
@given(data=st.binary(max_size=3000))
def test_random_bytes_as_drive_log(tmp_path, capsys, data):
    rc, _ = run_in_process(tmp_path, {"d.csv": data}, ["replay", "d.csv"], capsys)
    assert rc == 2


@FUZZ
@given(cut=st.integers(0, len(GOOD) - 1))
def test_truncated_drive_logs(tmp_path, capsys, cut):
    run_in_process(tmp_path, {"d.csv": GOOD[:cut].encode()}, ["compare", "d.csv"], capsys)


# --- YAML configs ----------------------------------------------------------------------------

CONFIGS = {"geometry": defaults.geometry_path(), "washout": defaults.washout_path(), "map": defaults.map_path()}
yaml_leaf = st.one_of(st.none(), st.booleans(), st.integers(-10**9, 10**9), st.floats(allow_nan=True),
                      st.text(max_size=10), st.lists(st.floats(-5, 5), max_size=8))
yaml_value = st.recursive(yaml_leaf, lambda inner: st.one_of(
    st.lists(inner, max_size=6), st.dictionaries(st.text(max_size=8), inner, max_size=5)), max_leaves=12)


def _paths(data, prefix=()):
    if isinstance(data, dict):
        for k, v in data.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


@st.composite
def mangled_yaml(draw) -> tuple[str, bytes]:
    which = draw(st.sampled_from(sorted(CONFIGS)))
    data = yaml.safe_load(CONFIGS[which].read_text(encoding="utf-8"))
    paths = list(_paths(data))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "delete", "add"]))
        try:
            if action == "replace":
                parent[path[-1]] = draw(yaml_value)
            elif action == "delete":
                del parent[path[-1]]
            elif isinstance(parent, dict):
                parent[draw(st.text(max_size=8))] = draw(yaml_value)
        except (KeyError, IndexError, TypeError):
            pass
        paths = list(_paths(data))
        if not paths:
            break
    text = yaml.safe_dump(data, allow_unicode=True)
    if draw(st.booleans()):
        text = text[: draw(st.integers(0, len(text)))]
    return which, text.encode("utf-8")


@FUZZ
@given(case=mangled_yaml())
def test_mangled_yaml_configs(tmp_path, capsys, case):
    which, data = case
    drive = (Path(__file__).resolve().parents[1] / "sample_drives" / "racekeeper_mettet_r8.csv").read_bytes()
    run_in_process(tmp_path, {"d.csv": drive, "c.yaml": data},
                   ["replay", "d.csv", "--algorithm", "adaptive", f"--{which}", "c.yaml"], capsys)


@FUZZ
@given(data=st.one_of(st.binary(max_size=500), st.text(max_size=300).map(str.encode)),
       which=st.sampled_from(["geometry", "washout", "map", "profile", "params"]))
def test_random_bytes_as_yaml(tmp_path, capsys, data, which):
    drive = GOOD.encode()
    run_in_process(tmp_path, {"d.csv": drive, "c.yaml": data}, ["replay", "d.csv", f"--{which}", "c.yaml"], capsys)


# --- a few through the real command ----------------------------------------------------------


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=mangled_csv())
def test_mangled_drive_logs_real_command(tmp_path, data):
    _clean(tmp_path)
    (tmp_path / "d.csv").write_bytes(data)
    before = listing(tmp_path)
    res = subprocess.run([*mca_command(), "replay", "d.csv", "--out", "out", "--quiet", "--no-plots"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode in (0, 2), res.stderr
    assert "Traceback" not in res.stderr and "internal error" not in res.stderr
    if res.returncode == 2:
        assert listing(tmp_path) == before and res.stderr.count("\n") == 1
