"""Hostile input (docs/errors.md): every reader and config loader, given what a careless user
or an attacker might send — devices, FIFOs, alias bombs, deep nesting, files without a line
break, outputs aimed at inputs, servers that are not Dask — ends quickly with exit 2 and one
line, writes nothing and leaves every input as it was.

The named cases run in one child process under a memory limit (RLIMIT_AS, 6 GB) with a time
limit per case, through `mca_cli.cli.main`, so a case that would take the machine down fails
here instead. Generated cases (hypothesis) run in this process: they are small by
construction."""

from __future__ import annotations

import hashlib
import json
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from commandline import mca_command
from mca_cli.cli import main

ROOT = Path(__file__).resolve().parents[1]
MEMORY_LIMIT = 6 << 30
CASE_SECONDS = 60

# The child: RLIMIT_AS first, then every case through main() with an alarm; one JSON line of
# results per case on stdout.
CHILD = r"""
import io, json, os, resource, signal, sys, time
resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[1]), int(sys.argv[1])))
limit = int(sys.argv[2])
from mca_cli.cli import main

class Late(BaseException):
    pass

def late(signum, frame):
    raise Late()

signal.signal(signal.SIGALRM, late)
for line in sys.stdin:
    case = json.loads(line)
    os.chdir(case["cwd"])
    err, real = io.StringIO(), sys.stderr
    sys.stderr = err
    t0 = time.perf_counter()
    signal.alarm(limit)
    try:
        code = main(case["argv"])
    except Late:
        code = "timeout"
    except MemoryError:
        code = "MemoryError"
    finally:
        signal.alarm(0)
        sys.stderr = real
    print(json.dumps({"code": code, "stderr": err.getvalue(), "s": time.perf_counter() - t0}), flush=True)
"""


def run_cases(cases: list[tuple[list[str], Path]]) -> list[dict]:
    """Each (argv, cwd) through main() in one child under MEMORY_LIMIT and CASE_SECONDS each."""
    lines = "".join(json.dumps({"argv": a, "cwd": str(c)}) + "\n" for a, c in cases)
    env = dict(os.environ, PYTHONPATH=str(ROOT), MCA_DEBUG="")
    got = subprocess.run([sys.executable, "-c", CHILD, str(MEMORY_LIMIT), str(CASE_SECONDS)], input=lines,
                         capture_output=True, text=True, env=env, timeout=CASE_SECONDS * len(cases) + 60, check=False)
    out = [json.loads(x) for x in got.stdout.splitlines() if x.startswith("{")]
    assert len(out) == len(cases), got.stderr[-2000:]
    return out


def snapshot(folder: Path) -> dict[str, str]:
    """Every file and folder under `folder`: its kind and, for a regular file, its content's hash."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = "link:" + os.readlink(p)
        elif p.is_fifo():
            out[rel] = "fifo"
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[rel] = "dir"
    return out


# --- the inputs ----------------------------------------------------------------------------------

def log_text(n: int = 400, rate_hz: float = 100.0) -> str:
    t = np.arange(n) / rate_hz
    a = 0.5 * np.sin(2 * np.pi * 0.3 * t)
    rows = [f"{ti:.4f},{ai:.5f},{-ai:.5f},0,{0.1 * ai:.5f},0,{0.2 * ai:.5f}" for ti, ai in zip(t, a)]
    return "time,ax,ay,az,wx,wy,wz\n" + "\n".join(rows) + "\n"


def bomb(levels: int = 9, width: int = 9) -> str:
    """A "billion laughs": `levels` anchors, each a list of `width` aliases of the one before."""
    lines = ["a0: &a0 [" + ", ".join(['"lol"'] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


GEOMETRY = (ROOT / "configs" / "geometry.yaml").read_text()
WASHOUT = (ROOT / "configs" / "washout.yaml").read_text()
PROFILE = "name: p\ntime: {column: time, unit: s}\naccel: {x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\n"


def geometry(**changes) -> str:
    import yaml

    data = yaml.safe_load(GEOMETRY)
    for key, value in changes.items():
        *path, last = key.split(".")
        d = data
        for k in path:
            d = d[k]
        d[last] = value
    return yaml.safe_dump(data)


def washout(**changes) -> str:
    import yaml

    data = yaml.safe_load(WASHOUT)
    for key, value in changes.items():
        section, name = key.split(".") if "." in key else (None, key)
        (data if section is None else data.setdefault(section, {}))[name] = value
    return yaml.safe_dump(data)


def not_dask_server() -> int:
    """A server on 127.0.0.1 that greets like SSH (Dask would read its banner as a length)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()

    def serve():
        while True:
            try:
                conn, _ = srv.accept()
                conn.sendall(b"SSH-2.0-OpenSSH_8.9p1\r\n")
            except OSError:
                return

    threading.Thread(target=serve, daemon=True).start()
    return srv.getsockname()[1]


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """A folder of hostile inputs beside a valid drive, and the cases run on them (each: a
    name, argv, the folder it runs in)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    d = tmp_path_factory.mktemp("hostile")
    (d / "drive.csv").write_text(log_text())
    os.mkfifo(d / "fifo")
    w = lambda name, text: (d / name).write_text(text) and name  # noqa: E731
    cases: list[tuple[str, list[str]]] = []
    add = lambda name, *argv: cases.append((name, list(argv)))  # noqa: E731

    # 1: unbounded reads of configs
    for opt in ("--geometry", "--washout", "--map", "--profile"):
        add(f"{opt} /dev/zero", "replay", "drive.csv", "--out", "o", opt, "/dev/zero")
        add(f"{opt} fifo", "replay", "drive.csv", "--out", "o", opt, "fifo")
    w("list_zero.yaml", "drives:\n  - {log: drive.csv, profile: /dev/zero}\n")
    add("drive list with a /dev/zero profile", "batch", "list_zero.yaml", "--out", "o", "--no-plots")
    w("huge.yaml", "name: x\ndescription: '" + "x" * (5 << 20) + "'\n")
    add("a 5 MB profile", "check", "drive.csv", "--profile", "huge.yaml")
    # 2: alias bombs under validated keys, deep nesting
    for key in ("name", "description", "accel.x", "csv.skip_lines", "mount", "files"):
        *sec, last = key.split(".")
        body = bomb() + (f"{sec[0]}:\n  {last}: *a8\n" if sec else f"{last}: *a8\n")
        add(f"alias bomb in profile {key}", "check", "drive.csv", "--profile", w(f"bomb_{key}.yaml", PROFILE.replace(
            f"{sec[0] if sec else last}:", f"{sec[0] if sec else last}_unused:") + body))
    add("alias bomb in a geometry", "replay", "drive.csv", "--out", "o", "--geometry",
        w("bomb_geo.yaml", bomb() + GEOMETRY.replace("name: generic-hexapod", "name: *a8")))
    add("alias bomb in a map", "replay", "drive.csv", "--out", "o", "--map",
        w("bomb_map.yaml", bomb() + "excursion: *a8\nvelocity: [0, 1]\nscale: [[1, 1]]\n"))
    add("nested 10 000 deep", "replay", "drive.csv", "--out", "o", "--washout",
        w("deep.yaml", "name: " + "[" * 10000 + "]" * 10000 + "\n"))
    # 3, 4: work without bound
    add("omct damping 1e6", "omct", "--out", "o", "--no-plots", "--washout", w("w_d6.yaml", washout(**{"tilt.damping": 1e6})))
    add("omct damping 1e-4", "omct", "--out", "o", "--no-plots", "--washout",
        w("w_d4.yaml", washout(**{"translation.damping": 1e-4})))
    add("rate_hz 1e7 in the washout", "replay", "drive.csv", "--out", "o", "--washout", w("w_r7.yaml", washout(rate_hz=1e7)))
    add("omct --amplitude-scale 1e300", "omct", "--out", "o", "--no-plots", "--amplitude-scale", "1e300")
    add("omct --amplitude-scale 1e-300", "omct", "--out", "o", "--no-plots", "--amplitude-scale", "1e-300")
    add("tune --cutoff-shift inf", "tune", "drive.csv", "--out", "t.yaml", "--free", "scale", "--cutoff-shift", "inf")
    add("tune --cutoff-shift 1e9", "tune", "drive.csv", "--out", "t.yaml", "--free", "scale", "--cutoff-shift", "1e9")
    add("tune --cutoff-shift 1e-9", "tune", "drive.csv", "--out", "t.yaml", "--free", "scale", "--cutoff-shift", "1e-9")
    # 5: logs read without bound
    add("replay /dev/zero", "replay", "/dev/zero", "--out", "o")
    add("replay a FIFO without writer", "replay", "fifo", "--out", "o")
    (d / "oneline.csv").write_bytes(b"time,ax,ay,az,wx,wy,wz\n" + b"1," * (3 << 20))
    add("a log without a line break", "replay", "oneline.csv", "--out", "o")
    (d / "nul.csv").write_bytes(b"\0" * (3 << 20))
    add("a log of NUL bytes", "check", "nul.csv")
    # 9: exit 3 where 2 is promised
    add("unit as a list", "check", "drive.csv", "--profile", w("u_list.yaml", PROFILE.replace("accel: {", "accel: {unit: [g], ")))
    add("unit as a mapping", "check", "drive.csv", "--profile",
        w("u_map.yaml", PROFILE.replace("gyro: {", "gyro: {unit: {a: 1}, ")))
    n = 300
    cols = {c: np.zeros(n) for c in ("ax", "ay", "az", "wx", "wy", "wz")}
    arrays = [pa.array(np.arange(n) / 100.0)] + [pa.array(v) for v in cols.values()] + [pa.array(np.ones(n))]
    pq.write_table(pa.Table.from_arrays(arrays, names=["time", *cols, "ax"]), d / "dup.parquet")
    add("a Parquet file with a duplicated column", "check", "dup.parquet")
    pq.write_table(pa.table({"time": np.arange(n) / 100.0, **cols, "ax": np.zeros(n, dtype=bool)}), d / "bool.parquet")
    add("a Parquet file with a bool column", "check", "bool.parquet")
    add("encoding idna", "check", "drive.csv", "--profile", w("e_idna.yaml", PROFILE + "csv: {encoding: idna}\n"))
    (d / "u16.csv").write_bytes(log_text().encode("utf-16-le"))
    add("utf-16 without a byte-order mark", "check", "u16.csv", "--profile", w("e_u16.yaml", PROFILE + "csv: {encoding: utf-16}\n"))
    port = not_dask_server()
    add("--scheduler to a server that is not Dask", "batch", "drive.csv", "--out", "o", "--scheduler",
        f"tcp://127.0.0.1:{port}")
    add("--scheduler plain tcp to another machine", "batch", "drive.csv", "--out", "o", "--scheduler",
        "tcp://192.0.2.7:8786")
    # 10: outputs aimed at inputs (by path, by hard link, by symlink)
    (d / "d").mkdir()
    (d / "d" / "traces.csv").write_text(log_text())
    add("replay d/traces.csv --out d --format parquet", "replay", "d/traces.csv", "--out", "d", "--format", "parquet",
        "--no-plots")
    add("replay d/traces.csv --out d", "replay", "d/traces.csv", "--out", "d", "--no-plots")
    add("runin x.csv --out x.csv", "runin", "drive.csv", "--out", "drive.csv")
    os.link(d / "drive.csv", d / "hard.csv")
    os.symlink("drive.csv", d / "soft.csv")
    add("runin through a hard link", "runin", "drive.csv", "--out", "hard.csv")
    add("convert through a symlink", "convert", "drive.csv", "--out", "soft.csv")
    add("convert onto itself", "convert", "drive.csv", "--out", "drive.csv")
    add("map generate over its geometry", "map", "generate", "--out", w("g.yaml", GEOMETRY), "--geometry", "g.yaml")
    # 12: degenerate geometries
    add("legs nearly horizontal", "replay", "drive.csv", "--out", "o", "--geometry",
        w("g_flat.yaml", geometry(neutral_height=0.01, **{"actuator.min_length": 0.3})))
    add("legs vertical and parallel", "replay", "drive.csv", "--out", "o", "--geometry", w("g_vert.yaml", geometry(
        **{"platform_joints.radius": 1.2, "platform_joints.angles_deg": [350, 10, 110, 130, 230, 250],
           "neutral_height": 1.25})))
    add("a joint circle of radius 1e300", "replay", "drive.csv", "--out", "o", "--geometry",
        w("g_huge.yaml", geometry(**{"base_joints.radius": 1e300})))
    # 13, 15, 17, 18
    add("a duplicated key", "check", "drive.csv", "--profile", w("dupkey.yaml", PROFILE + "accel: {x: ay}\n"))
    lines = log_text().splitlines()
    lines[50] = lines[50].split(",", 1)[0] + ",1_000," + ",".join(lines[50].split(",")[2:])
    (d / "under.csv").write_text("\n".join(lines) + "\n")
    add("a cell 1_000", "check", "under.csv")
    lines[50] = lines[50].replace("1_000", "\u0661\u0662")
    (d / "digits.csv").write_text("\n".join(lines) + "\n")
    add("a cell of Arabic-Indic digits", "check", "digits.csv")
    add("unknown key where none is expected", "check", "drive.csv", "--profile",
        w("files_bad.yaml", PROFILE + "files: {bogus: x.csv}\n"))
    add("--a-stop inf", "map", "generate", "--out", "m.yaml", "--a-stop", "inf")
    add("map axes x1e300", "replay", "drive.csv", "--out", "o", "--map", w("m_huge.yaml",
        "excursion: [0, 1e300]\nvelocity: [-1e300, 1e300]\nscale: [[1, 1], [0.5, 0.5]]\n"))
    return d, cases


# A few of the cases' lines, word for word where the wording is the point.
MESSAGES = {
    "--geometry /dev/zero": "/dev/zero: is a character device (expected a YAML file)",
    "--profile fifo": "fifo: is a FIFO (named pipe) (expected a YAML file)",
    "alias bomb in profile name": "expands, through its aliases (*name), to more than 250,000 values",
    "omct damping 1e6": "key 'tilt': its slowest pole decays at",
    "omct --amplitude-scale 1e-300": "--amplitude-scale: expected a multiple from 0.001 to 1000",
    "tune --cutoff-shift inf": "--cutoff-shift: expected a positive finite factor, got inf",
    "tune --cutoff-shift 1e9": "--cutoff-shift: 1e+09 puts translation.cutoff_hz at 6e+08 Hz; expected a factor",
    "tune --cutoff-shift 1e-9": "--cutoff-shift: 1e-09 slows translation.first_order_cutoff_hz's filter to a decay of",
    "a log without a line break": "oneline.csv: line 2: a line longer than 1 MB with no line break",
    "replay d/traces.csv --out d --format parquet": "d/traces.csv: --out: is an input of this run",
    "runin through a hard link": "(the same file as the input drive.csv)",
    "legs vertical and parallel": "its leg Jacobian at neutral has condition number inf",
    "a duplicated key": "line 5: key 'accel' appears twice (first on line 3",
    "a cell 1_000": "row 51, column 'ax': expected a number, got '1_000'",
    "--scheduler to a server that is not Dask": "is not a Dask scheduler (it sent 'SSH-2.0-OpenSSH_'",
    "--scheduler plain tcp to another machine": "a plain tcp:// connection to another machine",
    "unknown key where none is expected": "unknown key (expected one of accel, gyro, orientation, speed)",
}


def test_every_hostile_case_ends_with_one_line_exit_2_and_touches_nothing(hostile):
    d, cases = hostile
    before = snapshot(d)
    results = run_cases([(argv, d) for _, argv in cases])
    failed = []
    for (name, _argv), r in zip(cases, results):
        lines = [x for x in r["stderr"].splitlines() if not x.startswith("mca: warning: ")]
        ok = (r["code"] == 2 and len(lines) == 1 and ": error: " in lines[0] and "Traceback" not in r["stderr"]
              and "internal error" not in r["stderr"] and r["s"] < CASE_SECONDS
              and MESSAGES.get(name, "") in r["stderr"])
        if not ok:
            failed.append(f"{name}: exit {r['code']} after {r['s']:.1f} s: {r['stderr'][-300:]!r}")
    assert not failed, "\n".join(failed)
    assert set(MESSAGES) <= {name for name, _ in cases}
    assert snapshot(d) == before   # nothing written, nothing removed, every input as it was


# --- valid input that looks hostile: the right result, with a warning where it is ambiguous ----------

def test_exponent_floats_and_the_slow_log_warning(tmp_path, capsys):
    """1e2 is a number in every config; whole-number stamps one apart are read as seconds, with
    a warning naming milliseconds (a 1 kHz log of 120 s would otherwise pass as 33 h at 1 Hz)."""
    from mca_cli.config.yamlio import read_yaml_mapping

    (tmp_path / "w.yaml").write_text("a: 1e2\nb: 1.0e7\nc: -2E-3\nd: .5e1\ne: '1e2'\n")
    assert read_yaml_mapping(tmp_path / "w.yaml") == {"a": 100.0, "b": 1e7, "c": -0.002, "d": 5.0, "e": "1e2"}
    n = 2000
    t = np.arange(n)
    a = 0.3 * np.sin(2 * np.pi * t / 500)
    np.savetxt(tmp_path / "ms.csv", np.column_stack([t, a, a, a * 0, a * 0, a * 0, a * 0]),
               fmt=["%d"] + ["%.5g"] * 6, delimiter=",", header="time,ax,ay,az,wx,wy,wz", comments="")
    assert main(["check", str(tmp_path / "ms.csv")]) == 0
    out, err = capsys.readouterr()   # check lists the warning in its summary, once
    assert "whole numbers 1 apart, read as seconds: a 1 Hz log lasting 0.555 h" in out and "whole" not in err
    assert "(a 1 kHz log of 1.999 s), set time.unit: ms" in out
    assert main(["replay", str(tmp_path / "ms.csv"), "--out", str(tmp_path / "o"), "-q", "--no-plots"]) == 0
    assert "(a 1 kHz log of 1.999 s), set time.unit: ms" in capsys.readouterr().err, "other commands say it on stderr"
    np.savetxt(tmp_path / "short.csv", np.column_stack([t[:900], *[a[:900]] * 6]), fmt=["%d"] + ["%.5g"] * 6,
               delimiter=",", header="time,ax,ay,az,wx,wy,wz", comments="")
    assert main(["check", str(tmp_path / "short.csv")]) == 0
    assert "whole numbers" not in capsys.readouterr().out   # in ms it would last under 1 s: no doubt


@pytest.mark.parametrize("digits", [400, 5000])
def test_an_integer_beyond_the_floats_is_one_line_in_every_config(tmp_path, capsys, digits):
    """1 followed by 400 zeros is a YAML integer no float holds: it gave an internal error (exit 3)
    wherever a config's number is read (5000 digits: Python's own limit on int())."""
    import re

    huge = "1" + "0" * digits
    log = ROOT / "sample_drives" / "comma2k19_highway.csv"
    (tmp_path / "w.yaml").write_text(re.sub(r"cutoff_hz: [0-9.]+", f"cutoff_hz: {huge}", WASHOUT, count=1))
    (tmp_path / "g.yaml").write_text(GEOMETRY.replace("  radius: 1.2\n", f"  radius: -{huge}\n", 1))
    (tmp_path / "p.yaml").write_text(PROFILE.replace("unit: s}", f"unit: s, offset: {huge}}}"))
    for option, name in (("--washout", "w.yaml"), ("--geometry", "g.yaml"), ("--profile", "p.yaml")):
        assert main(["replay", str(log), option, str(tmp_path / name), "--out", str(tmp_path / "o"), "-q"]) == 2
        err = capsys.readouterr().err
        assert re.search(rf"{name}: line \d+: the integer '-?1000.* is beyond every floating-point number", err), err
        assert err.count("\n") == 1 and not (tmp_path / "o").exists()
    (tmp_path / "iso.yaml").write_text(PROFILE.replace("unit: s}", "format: iso, offset: 5}"))
    assert main(["check", str(log), "--profile", str(tmp_path / "iso.yaml")]) == 2
    assert "key 'time.offset': expected 'first' with time.format" in capsys.readouterr().err


def test_batch_folder_names_never_clash_with_the_batch_s_own_files():
    """A drive summary.csv.csv would get the folder summary.csv, beside the summary file: it gets
    summary.csv-2, settled before the work."""
    from mca_cli.commands.batch import _folder_names

    got = _folder_names([Path("a/summary.csv.csv"), Path("b/x.csv"), Path("c/x.csv"), Path("Summary.md.csv"),
                         Path("report.json.csv"), Path("d/..csv")])
    assert got == ["summary.csv-2", "x", "x-2", "Summary.md-2", "report.json-2", "drive"]
    # a renamed duplicate never takes a drive's own name, nor one that differs only in case
    got = _folder_names([Path("lap.csv"), Path("lap.txt"), Path("lap-2.csv"), Path("a/Lap.csv"), Path("x-2.csv"),
                         Path("x.csv"), Path("b/x.csv")])
    assert got == ["lap", "lap-2", "lap-2-2", "Lap-3", "x-2", "x", "x-3"]
    assert len({n.lower() for n in got}) == len(got)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from(["lap", "lap-2", "Lap", "lap-2-2", "x", "summary", "summary.csv", "report", ""]),
                min_size=1, max_size=12),
       st.lists(st.sampled_from([".csv", ".txt", ".parquet", ".csv.gz"]), min_size=12, max_size=12))
def test_batch_folder_names_are_unique_whatever_the_drives_are_called(stems, suffixes):
    from mca_cli.commands.batch import KNOWN_OUTPUTS, _folder_names

    got = _folder_names([Path(f"d{i}") / (stem + suffixes[i]) for i, stem in enumerate(stems)])
    lowered = [n.lower() for n in got]
    assert len(set(lowered)) == len(got) and not set(lowered) & {k.lower() for k in KNOWN_OUTPUTS}


def test_mdf4_units_are_converted_without_a_profile_and_checked_against_one(tmp_path):
    from asammdf import MDF, Signal

    from mca_cli.config.profile import load_profile
    from mca_cli.conventions import G
    from mca_cli.errors import InputError
    from mca_cli.io.drive import read_drive

    t = np.arange(500) / 100.0
    a = 0.2 * np.sin(2 * np.pi * 0.5 * t)

    def write(units: dict[str, str], name="d.mf4"):
        m = MDF(version="4.10")
        m.append([Signal(a * (i + 1), t, name=c, unit=units.get(c, "")) for i, c in enumerate(("ax", "ay", "az"))])
        m.append([Signal(a * (i + 1), t, name=c, unit=units.get(c, "")) for i, c in enumerate(("wx", "wy", "wz"))])
        m.save(tmp_path / name, overwrite=True)
        m.close()
        return tmp_path / name

    got = read_drive(write({"ax": "g", "wz": "deg/s", "ay": "m/s²"}))
    np.testing.assert_allclose(got.accel_mps2[:, 0], a * G, rtol=1e-12)
    np.testing.assert_allclose(got.accel_mps2[:, 1], 2 * a, rtol=1e-12)
    np.testing.assert_allclose(got.omega_radps[:, 2], 3 * a * np.pi / 180, rtol=1e-12)
    with pytest.raises(InputError, match="channel 'ax': its unit is 'V'"):
        read_drive(write({"ax": "V"}))
    prof = tmp_path / "p.yaml"
    prof.write_text("accel: {unit: m/s^2, x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\n")
    with pytest.raises(InputError, match="the file states unit 'g', the profile 'm/s\\^2'"):
        read_drive(write({"ax": "g"}), load_profile(prof))
    prof.write_text("accel: {unit: g, x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\n")
    got = read_drive(write({"ax": "g"}), load_profile(prof))
    np.testing.assert_allclose(got.accel_mps2[:, 0], a * G, rtol=1e-12)


def test_mdf4_duplicated_channel_names_are_refused(tmp_path):
    from asammdf import MDF, Signal

    from mca_cli.errors import InputError
    from mca_cli.io.drive import read_drive

    t = np.arange(300) / 100.0
    m = MDF(version="4.10")
    for _ in range(2):
        m.append([Signal(np.zeros(t.size), t, name=c) for c in ("ax", "ay", "az", "wx", "wy", "wz")])
    m.save(tmp_path / "two.mf4", overwrite=True)
    m.close()
    with pytest.raises(InputError, match="channel 'ax' appears 2 times"):
        read_drive(tmp_path / "two.mf4")


# --- properties -----------------------------------------------------------------------------------

@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1))
def test_every_hexapod_of_the_valid_family_passes_the_condition_check(seed):
    """The family of tests/hexapods.py (compact rigs to full-size platforms) is accepted: the
    bound on the leg Jacobian's condition refuses degenerate platforms only."""
    from hexapods import random_hexapod

    from mca_cli.config.geometry import MAX_CONDITION, leg_jacobian_condition

    geo = random_hexapod(np.random.default_rng(seed))
    assert leg_jacobian_condition(geo) < MAX_CONDITION / 2


def test_the_condition_number_against_an_independent_computation():
    """κ by the Jacobian written out here from finite differences of the leg lengths (eq. 2)."""
    from mca_cli.config.geometry import leg_jacobian_condition, load_geometry
    from mca_cli.core.kinematics import leg_lengths

    geo = load_geometry(ROOT / "configs" / "geometry.yaml")
    r = float(np.sqrt(np.mean(np.sum(geo.platform_joints_m ** 2, axis=1))))
    h = 1e-6
    cols = []
    for k in range(6):   # a small twist: translations [m], rotations [rad] (scaled by r)
        d = np.zeros(6)
        d[k] = h if k < 3 else h / r
        cols.append((leg_lengths(d[None], geo)[0] - leg_lengths(-d[None], geo)[0]) / (2 * h))
    sv = np.linalg.svd(np.array(cols).T, compute_uv=False)
    assert leg_jacobian_condition(geo) == pytest.approx(sv[0] / sv[-1], rel=1e-6)


YAML_PIECES = st.sampled_from(["&a [1, 2]", "*a", "[", "]", "{", "}", ": ", "- ", "\n", "  ", "1e2", "'x'", "null",
                               "!!python/object:os.system", "? ", "<<: *a", "~", "\t", "#", "\x00", "\xff", "x: 1",
                               "name: n", "accel:", "unit: [g]", "x: ax", "1_000", "drives:", "kind: mca-latched-parameters",
                               "excursion: [0, 1]", "scale: [[1, 1]]", "rate_hz: 1e9", "damping: 1e6"])


def _loaders(tmp: Path):
    from mca_cli.config.cost import load_cost
    from mca_cli.config.drivelist import read_drive_list
    from mca_cli.config.geometry import load_geometry
    from mca_cli.config.latched import load_latched
    from mca_cli.config.profile import load_profile
    from mca_cli.config.scalemap import load_map
    from mca_cli.config.washout import load_washout

    geometry_file = ROOT / "configs" / "geometry.yaml"
    return (load_profile, load_geometry, load_washout, load_map, load_cost, read_drive_list,
            lambda p: load_latched(p, geometry_path=geometry_file))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(st.lists(YAML_PIECES, max_size=30))
def test_generated_configs_are_loaded_or_refused_by_every_loader(tmp_path_factory, pieces):
    """Any text as any config: loaded, or InputError (one line naming the file) — nothing else."""
    from mca_cli.errors import InputError

    d = tmp_path_factory.mktemp("gen")
    path = d / "c.yaml"
    path.write_bytes("".join(pieces).encode("utf-8", "surrogateescape"))
    for load in _loaders(d):
        try:
            load(path)
        except InputError as err:
            assert str(err).startswith(str(path)) and "\n" not in str(err), err


LOG_PIECES = st.sampled_from(["time,ax,ay,az,wx,wy,wz\n", "0,0,0,0,0,0,0\n", "0.01,1,2,3,4,5,6\n", ",", "\n",
                              "\r\n", '"', "nan", "inf", "1e308", "-", "1_0", "\u0661", "\x00", "\xff", ";", " ",
                              "0.02,0,0,0,0,0,0\n", "time\n", "1e-300"])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(st.lists(LOG_PIECES, max_size=60), st.sampled_from([".csv", ".parquet", ".mf4"]))
def test_generated_logs_are_read_or_refused(tmp_path_factory, pieces, suffix):
    """Any bytes as a log, of any suffix: read, or InputError naming the file — nothing else."""
    from mca_cli.errors import InputError
    from mca_cli.io.log import DriveLog

    d = tmp_path_factory.mktemp("genlog")
    path = d / f"g{suffix}"
    path.write_bytes("".join(pieces).encode("utf-8", "surrogateescape"))
    try:
        log = DriveLog(path)
        for _ in log.pieces(log.scan()):
            pass
    except InputError as err:
        assert str(err).startswith(path.name) or str(err).startswith(str(path)), err
        assert "\n" not in str(err)


def _run(argv: list[str]) -> tuple[int, str]:
    """main(argv) with its stderr captured."""
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


def test_dask_addresses_plain_only_on_this_machine_unless_insecure():
    pytest.importorskip("distributed")
    from mca_cli.commands.cluster import check_address, host_port
    from mca_cli.errors import InputError

    assert host_port("tcp://[::1]:8786") == ("tcp", "::1", 8786)
    assert host_port("10.0.0.2:8786") == ("tcp", "10.0.0.2", 8786)
    for ok in ("tcp://127.0.0.1:8786", "localhost:8786", "tcp://[::1]:1", "tls://10.0.0.2:8786"):
        check_address(ok, insecure=False)
    for plain in ("tcp://10.0.0.2:8786", "sim-cluster:8786", "ucx://10.0.0.2:8786"):
        with pytest.raises(InputError, match="plain .*:// connection to another machine"):
            check_address(plain, insecure=False)
        check_address(plain, insecure=True)
    with pytest.raises(InputError, match="is empty"):
        check_address(" ", insecure=True)


def test_a_full_disk_names_the_output_not_the_staging_path(tmp_path):
    """The file system's refusals (disk full, read-only) are one line naming the output; the
    staging folder is gone."""
    import errno

    from mca_cli.errors import InputError
    from mca_cli.io.outputs import staged_file, staged_output

    full = r"/o/traces.csv: --out: cannot be written \(No space left on device\)"
    with pytest.raises(InputError, match=full), staged_output(tmp_path / "o") as stage:
        raise OSError(errno.ENOSPC, "No space left on device", str(stage.path("traces.csv")))
    read_only = r"/x.yaml: --out: cannot be written \(Read-only file system\)"
    with pytest.raises(InputError, match=read_only), staged_file(tmp_path / "x.yaml"):
        raise OSError(errno.EROFS, "Read-only file system")
    assert list(tmp_path.iterdir()) == []


def test_out_as_a_dangling_link_is_refused_before_the_work_and_long_names_are_written(tmp_path, capsys):
    """A dangling --out link (or a loop) failed after the whole run with "File exists"; an --out
    name near the file system's 255 bytes failed on the staging folder's longer name."""
    log = ROOT / "sample_drives" / "comma2k19_highway.csv"
    (tmp_path / "dangle").symlink_to(tmp_path / "nowhere" / "x")
    (tmp_path / "loop1").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop1")
    for name in ("dangle", "loop1"):
        assert main(["replay", str(log), "--out", str(tmp_path / name), "-q", "--no-plots"]) == 2
        err = capsys.readouterr().err
        assert f"{name}: --out: is a symbolic link that leads nowhere" in err and err.count("\n") == 1, err
    long_dir, long_file = "日" * 80, "a" * 244 + ".csv"      # 240 and 248 bytes: legal names
    assert main(["replay", str(log), "--out", str(tmp_path / long_dir), "-q", "--no-plots"]) == 0
    assert (tmp_path / long_dir / "report.json").exists()
    assert main(["convert", str(log), "--out", str(tmp_path / long_file)]) == 0
    assert (tmp_path / long_file).stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["dangle", "loop1", "loop2", long_dir, long_file])


def test_a_full_temporary_folder_is_named_with_what_to_set(tmp_path, monkeypatch, capsys):
    """A spool's file has a temporary name: its ENOSPC named no file and no way out."""
    import errno
    import tempfile

    from mca_cli.errors import InputError
    from mca_cli.io import drive_spool

    class Full:
        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def close(self):
            pass

    real_init = drive_spool.ColumnSpool.__init__

    def init(self, path, width):
        real_init(self, path, width)
        self._fh.close()
        self._fh = Full()

    monkeypatch.setattr(drive_spool.ColumnSpool, "__init__", init)
    log = ROOT / "sample_drives" / "comma2k19_highway.csv"
    assert main(["compare", str(log), "--out", str(tmp_path / "c"), "-q", "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mca: error: {tempfile.gettempdir()}/") and err.count("\n") == 1, err
    assert ": no room to spool the drives (No space left on device) (the temporary folder: set TMPDIR to one " \
           "with room); expected room for a copy of each drive at the MCA rate" in err, err
    assert not (tmp_path / "c").exists()
    # a spool beside the outputs (a cluster's workers must see it) is named without TMPDIR
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path / "elsewhere"))
    spool = drive_spool.ColumnSpool(tmp_path / "beside.f64", 7)
    with pytest.raises(InputError, match=r"^.*: no room to spool the drives \(No space left on device\); expected"):
        spool.append(np.zeros((3, 7)))


def test_out_in_a_folder_that_makes_no_folder_names_the_output(tmp_path, monkeypatch, capsys):
    """/proc exists but makes no folder: making the staging folder there fails with "no such
    file", which must name --out, not the staging folder."""
    import tempfile

    def no_folder(prefix="", dir=None, **_):
        raise FileNotFoundError(2, "No such file or directory", os.path.join(dir, prefix + "abc"))

    monkeypatch.setattr(tempfile, "mkdtemp", no_folder)
    log = ROOT / "sample_drives" / "comma2k19_highway.csv"
    assert main(["replay", str(log), "--out", str(tmp_path / "x"), "-q", "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'x'}: --out: cannot be written (no folder can be made in {tmp_path})" in err
    assert "staging" not in err and list(tmp_path.iterdir()) == []


def test_a_slow_log_cut_into_spans_resamples_to_the_same_bits(tmp_path):
    """A 1 Hz log whose one chunk spans many blocks of grid samples: cut into spans of a block
    (stream._spans) it gives, to the bit, what the whole drive resampled at once gives."""
    from mca_cli.io.drive import read_drive
    from mca_cli.io.resample import resample_drive
    from mca_cli.io.stream import file_blocks

    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.9, 1.1, 600))   # irregular: the linear resampler
    x = 0.05 * rng.standard_normal((t.size, 6))
    np.savetxt(tmp_path / "slow.csv", np.column_stack([t, x]), fmt="%.6f", delimiter=",",
               header="time,ax,ay,az,wx,wy,wz", comments="")
    whole = resample_drive(read_drive(tmp_path / "slow.csv"), 100.0)
    blocks = file_blocks(tmp_path / "slow.csv", 100.0, block_samples=777)
    parts = list(blocks)
    assert max(p[0].size for p in parts) == 777 and len(parts) > 70
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), whole.time_s)
    np.testing.assert_array_equal(np.vstack([p[1] for p in parts]), whole.accel_mps2)
    np.testing.assert_array_equal(np.vstack([p[2] for p in parts]), whole.omega_radps)


def test_a_compression_bomb_is_refused_while_streaming_and_leaves_no_temporary_copy(tmp_path, capsys, monkeypatch):
    """A 16 MiB Parquet 'log' of zeros, gzip- and zstd-compressed to a few KiB, against a cap
    lowered to 1 MiB, once by the ceiling and once by the free temporary space: one line naming
    the file and the limit, exit 2, and no partial copy left in the temporary folder."""
    import gzip
    from collections import namedtuple

    import zstandard

    from mca_cli.io import compression

    zeros = bytes(16 << 20)   # after each format's magic: a bomb passes the first block's check
    logs = [tmp_path / "bomb.parquet.gz", tmp_path / "bomb.mf4.zst"]
    logs[0].write_bytes(gzip.compress(b"PAR1" + zeros))
    logs[1].write_bytes(zstandard.ZstdCompressor().compress(b"MDF     4.10    " + zeros))
    assert all(p.stat().st_size < 64 << 10 for p in logs)
    usage = namedtuple("usage", "total used free")

    def temporary_files() -> set[Path]:   # other reads of this process keep their copies until exit
        return {p for t in compression._TEMP for p in Path(t.name).rglob("*") if p.is_file()}

    for log, limit in ((logs[0], "ceiling"), (logs[1], "free space")):
        before = temporary_files()
        with monkeypatch.context() as m:
            if limit == "ceiling":
                m.setattr(compression, "MAX_DECOMPRESSED_BYTES", 1 << 20)
            else:
                m.setattr(compression.shutil, "disk_usage", lambda _p: usage(4 << 20, 2 << 20, 2 << 20))
            assert main(["check", str(log)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"mca: error: {log}: decompresses to more than 1 MiB"), err
        assert temporary_files() == before and compression._TEMP


def test_a_numpy_runtime_warning_is_one_mca_warning_line(tmp_path, capsys, monkeypatch):
    """A floating-point warning that still arises inside a command (here forced: an overflow and
    an invalid value while the profile is built) reaches the user as one `mca: warning:` line
    each, never as Python's warning text with its source line."""
    import mca_cli.config.profile as profile_module

    real = profile_module.as_profile

    def overflowing(*args, **kwargs):
        big = np.array([1e308])
        _ = big * 10.0, np.array([np.inf]) - np.inf   # RuntimeWarning: overflow, invalid value
        return real(*args, **kwargs)

    monkeypatch.setattr(profile_module, "as_profile", overflowing)
    drive = Path(__file__).resolve().parents[1] / "sample_drives" / "racekeeper_mettet_r8.csv"
    with np.errstate(all="warn"):
        assert main(["check", str(drive)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    said = [line for line in err if "encountered" in line]
    assert len(said) == 2 and all(line.startswith("mca: warning: test_hostile.py:") for line in said), err
    assert "overflow encountered in multiply" in said[0] and "invalid value encountered in subtract" in said[1]
    assert not any("RuntimeWarning" in line or "big * 10.0" in line for line in err), err


# --- a command among other processes: its log through a descriptor, its children ------------

HIGHWAY = ROOT / "sample_drives" / "comma2k19_highway.csv"


def test_compare_of_a_log_named_like_its_output_refuses_and_keeps_it(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    log = out / "summary.csv"
    log.write_bytes(HIGHWAY.read_bytes())
    res = subprocess.run([*mca_command(), "compare", str(log), "--out", str(out), "-q", "--no-plots"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "input" in res.stderr, res.stderr
    assert log.read_bytes() == HIGHWAY.read_bytes()


def test_a_log_given_as_an_inherited_descriptor_is_read(tmp_path):
    with open(HIGHWAY, "rb") as fh:
        fd = fh.fileno()
        res = subprocess.run([*mca_command(), "replay", f"/dev/fd/{fd}", "--out", str(tmp_path / "out"), "-q",
                              "--no-plots"], capture_output=True, text=True, timeout=120, pass_fds=(fd,))
    assert res.returncode == 0, res.stderr


def test_a_caller_that_ignores_sigchld_gets_the_replay(tmp_path):
    """Its children are reaped by the kernel: the plot and compile processes are still waited for."""
    import signal

    res = subprocess.run([*mca_command(), "replay", str(HIGHWAY), "--out", str(tmp_path / "out"), "-q"],
                         capture_output=True, text=True, timeout=120,
                         preexec_fn=lambda: signal.signal(signal.SIGCHLD, signal.SIG_IGN))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "out" / "actuators.png").exists()


WARN_TWICE = r"""
import sys
from mca_cli.cli import main
sys.exit(max(main(["replay", sys.argv[1], "--out", sys.argv[2], "-q", "--no-plots"]) for _ in range(2)))
"""


def test_a_reading_warning_shows_every_time_whatever_the_filters(tmp_path):
    """A reading rule's warning is shown at every call of main() in one process, and `-W error`
    does not turn it into a failure (io/log._warn raises it under "always")."""
    from mca_cli.io.drive import Drive, write_drive_csv

    n = 1200   # whole-number stamps one apart: the milliseconds warning of the time rules
    path = tmp_path / "whole_seconds.csv"
    write_drive_csv(Drive(np.arange(n, dtype=float), 0.1 * np.ones((n, 3)), np.zeros((n, 3)), "x"), path)
    res = subprocess.run([sys.executable, "-W", "error::UserWarning", "-c", WARN_TWICE, str(path),
                          str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("mca: warning: ") and "whole numbers 1 apart" in line
                                   for line in lines), res.stderr


@pytest.mark.parametrize("option, given, says", [
    ("--map", "configs/geometry.yaml", "is a geometry file, not a scale map (expected a scale map file, with excursion"),
    ("--washout", "maps/default.yaml", "is a scale map file, not a washout (expected a washout file"),
    ("--geometry", "configs/washout.yaml", "is a washout file, not a geometry (expected a geometry file"),
    ("--profile", "configs/cost.yaml", "is a cue cost file, not an input profile (expected an input profile file"),
    ("--cost", "configs/profiles/comma2k19_highway.yaml", "is an input profile file, not a cue cost"),
])
def test_a_config_of_another_kind_is_named_as_what_it_is(tmp_path, option, given, says):
    """A config given for the wrong option (a geometry as --map) is named as the kind it is, in one
    line, instead of the first key its reader misses."""
    root = Path(__file__).resolve().parents[1]
    res = subprocess.run([*mca_command(), "replay", str(root / "sample_drives" / "monza_qss_lap.csv"), option,
                          str(root / given), "--out", str(tmp_path / "o"), "-q"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2 and says in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert not (tmp_path / "o").exists()


def test_a_compressed_file_of_another_format_is_refused_at_its_first_block(tmp_path, capsys):
    """A .parquet.gz that holds a CSV (or 1 GiB of zeros) is refused from its first decompressed
    block: before, the whole content was decompressed into the temporary folder (10 GiB of zeros
    took 43 s and stayed there) and then pyarrow refused it."""
    import gzip

    csv_gz = tmp_path / "csv.parquet.gz"
    csv_gz.write_bytes(gzip.compress(b"time,ax,ay,az,wx,wy,wz\n0,0,0,0,0,0,0\n"))
    zeros = tmp_path / "zeros.mf4.gz"
    with gzip.open(zeros, "wb", compresslevel=1) as fh:
        for _ in range(64):
            fh.write(bytes(16 << 20))
    unfinished = tmp_path / "crash.mf4.gz"   # a logger's unfinalised file passes the first block
    unfinished.write_bytes(gzip.compress(b"UnFinMF 4.10    " + bytes(4096)))
    assert main(["check", str(unfinished)]) == 2
    err = capsys.readouterr().err
    assert "not readable as MDF" in err and "does not start as" not in err, err
    for log, what in ((csv_gz, "Parquet"), (zeros, "MDF4")):
        assert main(["check", str(log)]) == 2
        err = capsys.readouterr().err.strip()
        assert err == (f"mca: error: {log}: decompressed, it does not start as {what} does "
                       f"({repr(b'PAR1') if what == 'Parquet' else repr(b'MDF ') + ' or ' + repr(b'UnFinMF ')}); "
                       f"expected a compressed {what} drive log"), err


def test_the_command_line_leaves_no_temporary_copy(tmp_path):
    """`mca` ends its process with os._exit (which skips atexit): the decompressed copy of a
    compressed Parquet log is removed all the same, on success and on a refusal, and in a
    batch's worker processes."""
    import gzip
    import subprocess
    import sys

    import pandas as pd

    good = tmp_path / "good.parquet"
    n = 500
    pd.DataFrame({"time": np.arange(n) / 100.0, **{c: np.zeros(n) for c in ("ax", "ay", "wx", "wy", "wz")},
                  "az": np.zeros(n)}).to_parquet(good)
    (tmp_path / "good.parquet.gz").write_bytes(gzip.compress(good.read_bytes()))
    (tmp_path / "bad.parquet.gz").write_bytes(gzip.compress(b"PAR1 but no more"))
    temp = tmp_path / "tmp"
    temp.mkdir()
    for log, code in (("good.parquet.gz", 0), ("bad.parquet.gz", 2)):
        done = subprocess.run([sys.executable, "-m", "mca_cli", "check", str(tmp_path / log)], capture_output=True,
                              text=True, env={**os.environ, "TMPDIR": str(temp)})
        assert done.returncode == code, done.stderr
        assert list(temp.iterdir()) == [], list(temp.rglob("*"))
    # a batch's worker processes end without atexit: their copies go too
    logs = tmp_path / "logs"
    logs.mkdir()
    for k in range(3):
        (logs / f"l{k}.parquet.gz").write_bytes((tmp_path / "good.parquet.gz").read_bytes())
    done = subprocess.run([sys.executable, "-m", "mca_cli", "batch", str(logs), "--out", str(tmp_path / "b"),
                           "--jobs", "2", "-q", "--no-plots"], capture_output=True, text=True,
                          env={**os.environ, "TMPDIR": str(temp)})
    assert done.returncode == 0, done.stderr
    assert list(temp.iterdir()) == [], list(temp.rglob("*"))
