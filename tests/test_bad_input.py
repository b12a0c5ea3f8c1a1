"""Bad input through the real `mca` command (README.md, docs/errors.md).

Every malformed file or option value must give exit code 2, exactly one line on stderr of
the form ``mca: error: FILE: PLACE: PROBLEM (expected ...)`` (or ``mca CMD: error: ...`` for
a usage error), no traceback, and no file written anywhere. The explicit repair options
(--repair-nan-gap, --drop-duplicate-times) fix what they say and the report records it.

Every case runs through `mca_cli.cli.main` in process, and a few of each kind also through
the real installed `mca` console script in subprocesses, several at a time.
"""

from __future__ import annotations

import json
import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import yaml

from commandline import mca_command
from mca_cli.config import defaults

ROOT = Path(__file__).resolve().parents[1]
HEADER = "time,ax,ay,az,wx,wy,wz\n"
GEO_TEXT = defaults.geometry_path().read_text(encoding="utf-8")
WASH_TEXT = defaults.washout_path().read_text(encoding="utf-8")
MAP_DATA = yaml.safe_load(defaults.map_path().read_text(encoding="utf-8"))


def run_mca(args, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("MCA_DEBUG", None)
    return subprocess.run([*mca_command(), *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


def main_in(args, cwd: Path) -> subprocess.CompletedProcess:
    """`mca args` run in this process (mca_cli.cli.main) from the folder cwd: its exit code and
    what it wrote to stdout and stderr, as run_mca gives them."""
    import contextlib
    import io

    from mca_cli.cli import main

    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([str(a) for a in args])
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def rows(n: int = 300, dt: float = 0.01, cell=None) -> str:
    """n default-form data rows at dt; cell(k, column) may override a cell's text."""
    out = []
    for k in range(n):
        vals = [f"{k * dt:.4f}", f"{0.5 * np.sin(0.1 * k):.5f}", "0.2", "0.0", "0.0", "0.0", "0.01"]
        if cell is not None:
            for j in range(7):
                got = cell(k, j)
                if got is not None:
                    vals[j] = got
        out.append(",".join(vals))
    return "\n".join(out) + "\n"


GOOD = HEADER + rows()


def listing(folder: Path) -> dict[str, bytes]:
    """Every file below folder (hidden ones too) with its bytes."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))}


# --- the battery -------------------------------------------------------------------------
# Each case: files to write into its own folder {name: text or bytes}, the argv (the drive
# and config names are relative to the case folder; "--out out" is added for the commands
# that take a folder), and fragments the one stderr line must contain.

def geo_with(old: str, new: str) -> str:
    assert old in GEO_TEXT
    return GEO_TEXT.replace(old, new)


def map_with(**changes) -> str:
    data = json.loads(json.dumps(MAP_DATA))
    for key, fn in changes.items():
        data[key] = fn(data[key])
    return yaml.safe_dump(data)


def set_cell(table, i, j, v):
    table = [list(r) for r in table]
    table[i][j] = v
    return table


def other_geometry_latched() -> str:
    other = geo_with("neutral_height: 0.9764", "neutral_height: 0.98")
    import hashlib

    return yaml.safe_dump({
        "kind": "mca-latched-parameters", "mca_version": "0.1.0", "created": "2024-01-01T00:00:00+00:00",
        "scale": 0.7, "filter_factor": 0.8,
        "made_with": {"geometry": {"file": "geometry.yaml", "name": "other-hexapod",
                                   "sha256": hashlib.sha256(other.encode()).hexdigest()},
                      "washout": {"file": "washout.yaml", "sha256": "0" * 64},
                      "map": {"file": "default.yaml", "sha256": "0" * 64}},
        "drives": [{"file": "lap.csv"}]})


def latched_with(**changes) -> str:
    data = yaml.safe_load(other_geometry_latched())
    data.update(changes)
    return yaml.safe_dump(data)


NAN_RUN = HEADER + rows(cell=lambda k, j: "nan" if (j == 1 and 100 <= k < 110) else None)

CASES = {
    # drive logs: structure
    "empty": ({"d.csv": ""}, ["replay", "d.csv"], ["d.csv", "empty", "expected"]),
    "blank_lines_only": ({"d.csv": "\n \n\n"}, ["replay", "d.csv"], ["d.csv", "empty"]),
    "header_only": ({"d.csv": HEADER}, ["replay", "d.csv"], ["d.csv", "no data rows", "expected"]),
    "one_row": ({"d.csv": HEADER + rows(1)}, ["replay", "d.csv"], ["d.csv", "at least 2"]),
    "missing_column": ({"d.csv": GOOD.replace("wz\n", "yaw\n", 1)}, ["replay", "d.csv"],
                       ["d.csv: header (line 1): missing column 'wz'", "expected columns time, ax"]),
    "duplicated_column": ({"d.csv": GOOD.replace("ay,", "ax,", 1)}, ["replay", "d.csv"],
                          ["d.csv: header (line 1)", "'ax' appears twice", "expected unique"]),
    "no_header": ({"d.csv": rows()}, ["replay", "d.csv"], ["d.csv: header (line 1)", "column names are missing"]),
    "non_numeric": ({"d.csv": HEADER + rows(cell=lambda k, j: "abc" if (k, j) == (3, 2) else None)},
                    ["replay", "d.csv"], ["d.csv: row 5, column 'ay': expected a number, got 'abc'"]),
    "empty_cell": ({"d.csv": HEADER + rows(cell=lambda k, j: "" if (k, j) == (40, 3) else None)},
                   ["replay", "d.csv"], ["d.csv: row 42, column 'az'", "empty cell", "--repair-nan-gap"]),
    "nan": ({"d.csv": HEADER + rows(cell=lambda k, j: "NaN" if (k, j) == (50, 1) else None)},
            ["replay", "d.csv"], ["d.csv: row 52, column 'ax': expected a finite number, got 'NaN'"]),
    "inf": ({"d.csv": HEADER + rows(cell=lambda k, j: "inf" if (k, j) == (7, 6) else None)},
            ["replay", "d.csv"], ["d.csv: row 9, column 'wz'", "finite", "'inf'"]),
    "minus_inf": ({"d.csv": HEADER + rows(cell=lambda k, j: "-Infinity" if (k, j) == (9, 5) else None)},
                  ["replay", "d.csv"], ["row 11, column 'wy'", "finite"]),
    "nan_time": ({"d.csv": HEADER + rows(cell=lambda k, j: "nan" if (k, j) == (9, 0) else None)},
                 ["replay", "d.csv", "--repair-nan-gap", "1"], ["row 11, column 'time'", "finite"]),
    "clock_time": ({"d.csv": HEADER + rows(cell=lambda k, j: f"12:00:{k:02d}" if j == 0 else None)},
                   ["replay", "d.csv"], ["row 2, column 'time': expected a number, got '12:00:00'"]),
    "huge_value": ({"d.csv": HEADER + rows(cell=lambda k, j: "1e12" if (k, j) == (20, 2) else None)},
                   ["replay", "d.csv"], ["d.csv: row 22, column 'ay'", "beyond any vehicle motion", "expected"]),
    "ragged_row": ({"d.csv": GOOD + "3.5,1,2\n"}, ["replay", "d.csv"],
                   ["d.csv: row 302: expected 7 fields as in the header, got 3"]),
    "decimal_comma": ({"d.csv": HEADER + rows(cell=lambda k, j: "0,25" if j == 2 else None)},
                      ["replay", "d.csv"], ["d.csv: row 2", "decimal comma"]),
    "unterminated_quote": ({"d.csv": GOOD + '"3.5,1,2,3\n'}, ["replay", "d.csv"], ["d.csv: row 302"]),
    # drive logs: time
    "time_backwards": ({"d.csv": HEADER + rows(cell=lambda k, j: "0.5" if (k, j) == (100, 0) else None)},
                       ["replay", "d.csv"], ["d.csv: row 102, column 'time': time goes backwards",
                                             "expected strictly increasing"]),
    "duplicated_time": ({"d.csv": HEADER + rows(cell=lambda k, j: "0.9900" if (k, j) == (100, 0) else None)},
                        ["replay", "d.csv"], ["d.csv: row 102, column 'time': duplicated time stamp 0.99",
                                              "--drop-duplicate-times"]),
    "gap": ({"d.csv": HEADER + rows(cell=lambda k, j: f"{k * 0.01 + 5:.4f}" if (j == 0 and k >= 150) else None)},
            ["replay", "d.csv"], ["d.csv: row 152, column 'time': gap in the recording", "expected continuous"]),
    "too_short": ({"d.csv": HEADER + rows(50)}, ["replay", "d.csv"], ["d.csv", "0.490 s", "expected at least 1 s"]),
    # drive logs: delimiter and encoding
    "semicolons": ({"d.csv": GOOD.replace(",", ";")}, ["replay", "d.csv"],
                   ["d.csv: header (line 1)", "split by ';'", "expected comma-separated"]),
    "tabs": ({"d.csv": GOOD.replace(",", "\t")}, ["replay", "d.csv"], ["split by tab"]),
    "comment_line": ({"d.csv": "# logger v2, 100 Hz\n" + GOOD}, ["replay", "d.csv"],
                     ["d.csv: header (line 1): starts with '#', a comment", "set csv.header_line"]),
    "latin1": ({"d.csv": ("time,ax,ay,az,wx,wy,wz°\n" + rows()).encode("latin-1")},
               ["replay", "d.csv"], ["d.csv: line 1: byte 0xb0 is not utf-8", "expected a UTF-8"]),
    "latin1_cell": ({"d.csv": (HEADER + rows(cell=lambda k, j: "0.5°" if (k, j) == (30, 1) else None)).encode("latin-1")},
                    ["replay", "d.csv"], ["d.csv: line 32, column 'ax': byte 0xb0 is not utf-8 text"]),
    "utf16": ({"d.csv": GOOD.encode("utf-16")}, ["replay", "d.csv"], ["d.csv: line 1", "UTF-16", "expected UTF-8"]),
    "binary": ({"d.csv": bytes(range(256)) * 8}, ["replay", "d.csv"], ["d.csv: line 1", "NUL"]),
    "utf16_no_bom": ({"d.csv": GOOD.encode("utf-16-be")}, ["replay", "d.csv"],
                     ["d.csv: line 1", "UTF-16 text without a byte-order mark", "csv.encoding: utf-16-be"]),
    "parquet_named_csv": ({"d.csv": b"PAR1" + bytes(300)}, ["replay", "d.csv"], ["is a Parquet file", ".parquet"]),
    "gzip": ({"d.csv": b"\x1f\x8b\x08\x00" + bytes(200)}, ["replay", "d.csv"], ["d.csv"]),
    # drive logs: paths
    "missing_drive": ({}, ["replay", "nosuch.csv"], ["nosuch.csv: file not found", "expected"]),
    "drive_is_directory": ({"adir/x": "x"}, ["replay", "adir"], ["adir: is a directory", "expected a CSV"]),
    "gravity_included": ({"d.csv": HEADER + rows(cell=lambda k, j: "9.81" if j == 3 else None)},
                         ["replay", "d.csv"], ["d.csv: column 'az'", "gravity looks included", "expected"]),
    "bad_drive_in_compare": ({"d.csv": ""}, ["compare", "d.csv"], ["d.csv", "empty"]),
    "bad_drive_in_runin": ({"g.csv": GOOD, "d.csv": HEADER}, ["runin", "g.csv", "d.csv", "--out", "lat.yaml"],
                           ["d.csv", "no data rows"]),
    # repairs asked for but not possible
    "nan_run_too_long": ({"d.csv": NAN_RUN}, ["replay", "d.csv", "--repair-nan-gap", "0.05"],
                         ["d.csv: row 102, column 'ax'", "10 missing value(s)", "expected at most --repair-nan-gap 0.05"]),
    "nan_at_start": ({"d.csv": HEADER + rows(cell=lambda k, j: "nan" if (j == 2 and k < 2) else None)},
                     ["replay", "d.csv", "--repair-nan-gap", "1"], ["row 2, column 'ay'", "start of the log"]),
    "repair_gap_zero": ({"d.csv": GOOD}, ["replay", "d.csv", "--repair-nan-gap", "0"],
                        ["--repair-nan-gap: expected a positive number of seconds"]),
    "backwards_not_repaired": ({"d.csv": HEADER + rows(cell=lambda k, j: "0.5" if (k, j) == (100, 0) else None)},
                               ["replay", "d.csv", "--drop-duplicate-times"], ["time goes backwards"]),
    # input profiles
    "profile_unknown_unit": ({"d.csv": GOOD, "p.yaml": "name: p\naccel:\n  unit: furlong/s^2\n  x: ax\n"},
                             ["replay", "d.csv", "--profile", "p.yaml"],
                             ["p.yaml: key 'accel.unit': unknown unit 'furlong/s^2'", "expected one of"]),
    "profile_unknown_axis": ({"d.csv": GOOD, "p.yaml": "name: p\naccel:\n  q: ax\n"},
                             ["replay", "d.csv", "--profile", "p.yaml"], ["p.yaml: key 'accel.q': unknown key", "expected"]),
    "profile_column_not_in_log": ({"d.csv": GOOD, "p.yaml": "name: p\naccel:\n  x: AccX\n"},
                                  ["replay", "d.csv", "--profile", "p.yaml"],
                                  ["d.csv: header (line 1): no column 'AccX'", "accel.x", "p.yaml"]),
    "profile_bad_sign": ({"d.csv": GOOD, "p.yaml": "name: p\ngyro:\n  z: {column: wz, sign: 2}\n"},
                         ["replay", "d.csv", "--profile", "p.yaml"], ["key 'gyro.z.sign'", "expected 1 or -1"]),
    "profile_missing": ({"d.csv": GOOD}, ["replay", "d.csv", "--profile", "nosuch.yaml"], ["nosuch.yaml: file not found"]),
    "profile_is_list": ({"d.csv": GOOD, "p.yaml": "- accel\n- gyro\n"}, ["replay", "d.csv", "--profile", "p.yaml"],
                        ["p.yaml: top level: expected a YAML mapping of keys, got a list"]),
    # geometry
    "geometry_five_joints": ({"d.csv": GOOD, "g.yaml": geo_with(
        "platform_joints:          # s_o,i: platform frame, relative to the MRP [m]\n  radius: 0.8\n"
        "  angles_deg: [310, 50, 70, 170, 190, 290]\n  z: 0.0\n",
        "platform_joints:\n  - [0.5, -0.6, 0]\n  - [0.5, 0.6, 0]\n  - [0.3, 0.7, 0]\n  - [-0.8, 0.1, 0]\n"
        "  - [-0.8, -0.1, 0]\n")},
        ["replay", "d.csv", "--geometry", "g.yaml"], ["g.yaml: key 'platform_joints': expected 6 joints, got 5"]),
    "geometry_five_angles": ({"d.csv": GOOD, "g.yaml": geo_with("[350, 10, 110, 130, 230, 250]",
                                                               "[350, 10, 110, 130, 230]")},
                             ["replay", "d.csv", "--geometry", "g.yaml"],
                             ["g.yaml: key 'base_joints.angles_deg': expected a list of 6 angles"]),
    "geometry_min_ge_max": ({"d.csv": GOOD, "g.yaml": geo_with("min_length: 1.05", "min_length: 1.45")},
                            ["replay", "d.csv", "--geometry", "g.yaml"],
                            ["g.yaml: key 'actuator.min_length': expected min_length < max_length"]),
    "geometry_unreachable": ({"d.csv": GOOD, "g.yaml": geo_with("neutral_height: 0.9764", "neutral_height: 2.5")},
                             ["replay", "d.csv", "--geometry", "g.yaml"],
                             ["g.yaml: key 'neutral_height': neutral pose unreachable", "expected within"]),
    "geometry_negative_velocity": ({"d.csv": GOOD, "g.yaml": geo_with("max_velocity: 0.5", "max_velocity: -0.5")},
                                   ["replay", "d.csv", "--geometry", "g.yaml"],
                                   ["key 'actuator.max_velocity': expected a positive number"]),
    "geometry_key_misspelt": ({"d.csv": GOOD, "g.yaml": geo_with("max_length:", "max_lenght:")},
                              ["replay", "d.csv", "--geometry", "g.yaml"],
                              ["g.yaml: key 'actuator.max_length': missing (there is a key 'max_lenght': a misspelling?)"]),
    "geometry_missing": ({"d.csv": GOOD}, ["replay", "d.csv", "--geometry", "nosuch.yaml"],
                         ["nosuch.yaml: file not found", "expected"]),
    "geometry_empty": ({"d.csv": GOOD, "g.yaml": "# nothing here\n"}, ["replay", "d.csv", "--geometry", "g.yaml"],
                       ["g.yaml: file is empty (expected a YAML mapping"]),
    "geometry_is_list": ({"d.csv": GOOD, "g.yaml": "- 1\n- 2\n"}, ["replay", "d.csv", "--geometry", "g.yaml"],
                         ["g.yaml: top level: expected a YAML mapping of keys, got a list"]),
    "geometry_is_directory": ({"d.csv": GOOD, "gdir/a": "a"}, ["replay", "d.csv", "--geometry", "gdir"],
                              ["gdir: is a directory"]),
    "geometry_in_map_generate": ({"g.yaml": ""}, ["map", "generate", "--geometry", "g.yaml", "--out", "m.yaml"],
                                 ["g.yaml: file is empty"]),
    # washout
    "washout_not_a_number": ({"d.csv": GOOD, "w.yaml": "rate_hz: fast\n"}, ["replay", "d.csv", "--washout", "w.yaml"],
                             ["w.yaml: key 'rate_hz': expected a number, got 'fast'"]),
    "washout_bad_yaml": ({"d.csv": GOOD, "w.yaml": "rate_hz: [100,\n"}, ["replay", "d.csv", "--washout", "w.yaml"],
                         ["w.yaml: line 2, column 1: invalid YAML"]),
    "washout_tab_yaml": ({"d.csv": GOOD, "w.yaml": "tilt:\n\tscale: 1\n"}, ["replay", "d.csv", "--washout", "w.yaml"],
                         ["w.yaml: line 2", "invalid YAML"]),
    "washout_typo": ({"d.csv": GOOD, "w.yaml": WASH_TEXT.replace("cutoff_hz: 0.6", "cutof_hz: 0.6")},
                     ["replay", "d.csv", "--washout", "w.yaml"], ["w.yaml: key 'translation.cutof_hz': unknown key"]),
    "washout_cutoff_high": ({"d.csv": GOOD, "w.yaml": "rate_hz: 100\ntilt: {cutoff_hz: 20}\n"},
                            ["replay", "d.csv", "--washout", "w.yaml"], ["key 'tilt.cutoff_hz'", "expected a cut-off below"]),
    "washout_missing": ({"d.csv": GOOD}, ["compare", "d.csv", "--washout", "nosuch.yaml"], ["nosuch.yaml: file not found"]),
    # map
    "map_not_monotone": ({"d.csv": GOOD, "m.yaml": map_with(velocity=lambda v: v[:5] + [v[3]] + v[6:])},
                         ["replay", "d.csv", "--map", "m.yaml"], ["m.yaml: key 'velocity': axis not strictly increasing"]),
    "map_factor_above_one": ({"d.csv": GOOD, "m.yaml": map_with(scale=lambda t: set_cell(t, 3, 4, 1.5))},
                             ["replay", "d.csv", "--map", "m.yaml"], ["m.yaml: key 'scale[3][4]': expected a factor in (0, 1], got 1.5"]),
    "map_factor_zero": ({"d.csv": GOOD, "m.yaml": map_with(filter=lambda t: set_cell(t, 0, 0, 0))},
                        ["replay", "d.csv", "--map", "m.yaml"], ["key 'filter[0][0]': expected a factor in (0, 1]"]),
    "map_negative_factor": ({"d.csv": GOOD, "m.yaml": map_with(scale=lambda t: set_cell(t, 2, 2, -0.5))},
                            ["compare", "d.csv", "--map", "m.yaml"], ["key 'scale[2][2]'"]),
    "map_nan_factor": ({"d.csv": GOOD, "m.yaml": map_with(scale=lambda t: set_cell(t, 2, 3, float("nan")))},
                       ["replay", "d.csv", "--map", "m.yaml"], ["m.yaml: key 'scale[2][3]': expected a finite number"]),
    "map_text_factor": ({"d.csv": GOOD, "m.yaml": map_with(filter=lambda t: set_cell(t, 1, 0, "high"))},
                        ["replay", "d.csv", "--map", "m.yaml"], ["key 'filter[1][0]': expected a finite number, got 'high'"]),
    "map_wrong_shape": ({"d.csv": GOOD, "m.yaml": map_with(scale=lambda t: t[:-1])},
                        ["replay", "d.csv", "--map", "m.yaml"], ["key 'scale'", "expected"]),
    "map_missing": ({"d.csv": GOOD}, ["replay", "d.csv", "--map", "nosuch.yaml"], ["nosuch.yaml: file not found"]),
    "map_show_bad": ({"m.yaml": "excursion: [0, 1]\n"}, ["map", "show", "m.yaml", "--out", "m.png"],
                     ["m.yaml: key 'velocity': missing"]),
    # latched parameters
    "latched_other_geometry": ({"d.csv": GOOD, "l.yaml": other_geometry_latched()},
                               ["replay", "d.csv", "--params", "l.yaml"],
                               ["l.yaml: key 'made_with.geometry.sha256': made for another geometry ('other-hexapod')",
                                "--force-params"]),
    "latched_scale_above_one": ({"d.csv": GOOD, "l.yaml": latched_with(scale=1.5)},
                                ["replay", "d.csv", "--params", "l.yaml", "--force-params"],
                                ["l.yaml: key 'scale': expected a number <= 1"]),
    "latched_scale_zero": ({"d.csv": GOOD, "l.yaml": latched_with(scale=0)},
                           ["replay", "d.csv", "--params", "l.yaml", "--force-params"], ["key 'scale'"]),
    "latched_other_kind": ({"d.csv": GOOD, "l.yaml": GEO_TEXT}, ["replay", "d.csv", "--params", "l.yaml"],
                           ["l.yaml: key 'kind': missing; expected 'mca-latched-parameters'"]),
    "latched_wrong_kind": ({"d.csv": GOOD, "l.yaml": latched_with(kind="mca-map")},
                           ["compare", "d.csv", "--params", "l.yaml"], ["key 'kind': got 'mca-map'"]),
    "latched_drives_not_list": ({"d.csv": GOOD, "l.yaml": latched_with(drives=5)},
                                ["replay", "d.csv", "--params", "l.yaml", "--force-params"], ["key 'drives'"]),
    # option values
    "rate_zero": ({"d.csv": GOOD}, ["replay", "d.csv", "--rate-hz", "0"], ["--rate-hz: expected a positive"]),
    "rate_negative": ({"d.csv": GOOD}, ["replay", "d.csv", "--rate-hz", "-50"], ["--rate-hz: expected a positive"]),
    "rate_nan": ({"d.csv": GOOD}, ["replay", "d.csv", "--rate-hz", "nan"], ["--rate-hz", "expected"]),
    "rate_inf": ({"d.csv": GOOD}, ["compare", "d.csv", "--rate-hz", "inf"], ["--rate-hz", "expected"]),
    "rate_too_slow": ({"d.csv": GOOD}, ["replay", "d.csv", "--rate-hz", "2"], ["--rate-hz: 2 Hz is too slow"]),
    "rate_text": ({"d.csv": GOOD}, ["replay", "d.csv", "--rate-hz", "fast"],
                  ["mca replay: error: ", "'--rate-hz'", "--help"]),
    "algorithm_unknown": ({"d.csv": GOOD}, ["replay", "d.csv", "--algorithm", "foo"],
                          ["mca replay: error: ", "'--algorithm'", "foo"]),
    "decimate_zero": ({"d.csv": GOOD}, ["replay", "d.csv", "--decimate", "0"], ["'--decimate'"]),
    "unknown_option": ({"d.csv": GOOD}, ["replay", "d.csv", "--frobnicate"], ["--frobnicate"]),
    "unknown_trace_column": ({"d.csv": GOOD}, ["replay", "d.csv", "--columns", "l1,warp"], ["--columns", "'warp'"]),
    "trace_column_twice": ({"d.csv": GOOD}, ["replay", "d.csv", "--columns", "l1,l1"], ["--columns: names column 'l1' twice"]),
    "trace_columns_none": ({"d.csv": GOOD}, ["replay", "d.csv", "--columns", ",,"], ["--columns: names no column"]),
    "preview_without_mpc": ({"d.csv": GOOD}, ["compare", "d.csv", "--preview", "5"], ["--preview: is for the model-predictive controller's preview (--algorithm mpc; compare: --also mpc)"]),
    "also_classical": ({"d.csv": GOOD}, ["compare", "d.csv", "--also", "classical"],
                       ["--also: classical always runs in compare; --also adds optimal or mpc"]),
    "preview_beyond_horizon": ({"d.csv": GOOD}, ["replay", "d.csv", "--algorithm", "mpc", "--preview", "10"],
                               ["--preview: 10 s is beyond the controller's horizon of 4 s"]),
    "preview_error_without_preview": ({"d.csv": GOOD}, ["replay", "d.csv", "--algorithm", "mpc", "--preview-error", "2"],
                                      ["--preview-error: is the growth of a preview's error, and this run has no preview"]),
    "params_with_mpc": ({"d.csv": GOOD, "l.yaml": "scale: 0.5\n"}, ["replay", "d.csv", "--algorithm", "mpc", "--params", "l.yaml"],
                        ["--params: sets the washout's factors (classical, adaptive); --algorithm mpc runs no washout"]),
    "mode_with_optimal": ({"d.csv": GOOD}, ["replay", "d.csv", "--algorithm", "optimal", "--mode", "latch"],
                          ["--mode: sets the washout's factors"]),
    "mpc_preview_beyond_its_horizon": ({"d.csv": GOOD, "w.yaml": "mpc: {horizon_s: 2, preview_s: 3}\n"},
                                       ["replay", "d.csv", "--algorithm", "mpc", "--washout", "w.yaml"],
                                       ["w.yaml: key 'mpc.preview_s': 3 s is beyond horizon_s 2 s"]),
    "out_is_a_file": ({"d.csv": GOOD, "taken": "not a folder"}, ["replay", "d.csv", "--out", "taken"],
                      ["taken: --out: is an existing file (expected a directory"]),
    "out_under_a_file": ({"d.csv": GOOD, "taken": "x"}, ["compare", "d.csv", "--out", "taken/out"],
                         ["--out", "is a file, not a directory"]),
    "runin_out_is_a_directory": ({"d.csv": GOOD, "odir/a": "a"}, ["runin", "d.csv", "--out", "odir"],
                                 ["odir: --out: is a directory (expected a file name"]),
}

# Every case runs in process (mca_cli.cli.main, the console script's own function), which
# keeps the battery quick; these also run through the real installed command in a
# subprocess, one of each kind (a log, a YAML config, an option value, a usage error, an
# output path, each command that reads input).
SUBPROCESS = ["binary", "bad_drive_in_compare", "bad_drive_in_runin", "washout_bad_yaml", "map_show_bad",
              "geometry_in_map_generate", "rate_nan", "unknown_option", "out_is_a_file"]

FOLDER_COMMANDS = ("replay", "compare")


def _argv(argv: list[str]) -> list[str]:
    if argv[0] in FOLDER_COMMANDS and "--out" not in argv:
        argv = [*argv, "--out", "out"]
    return [*argv, "--quiet"] if argv[0] in ("replay", "compare", "runin") else argv


def _prepare(folder: Path, files: dict) -> None:
    folder.mkdir(parents=True)
    for name, content in files.items():
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8")


@pytest.fixture(scope="module")
def battery(tmp_path_factory):
    """All cases run once, four subprocesses at a time: name -> (before, after, result)."""
    root = tmp_path_factory.mktemp("bad_input")
    before = {}
    for name in SUBPROCESS:
        _prepare(root / name, CASES[name][0])
        before[name] = listing(root / name)

    def one(name):
        return name, run_mca(_argv(CASES[name][1]), cwd=root / name)

    with ThreadPoolExecutor(max_workers=4) as pool:
        results = dict(pool.map(one, SUBPROCESS))
    return {name: (before[name], listing(root / name), results[name]) for name in SUBPROCESS}


@pytest.mark.parametrize("name", SUBPROCESS)
def test_bad_input_exits_2_with_one_clear_line_and_writes_nothing(battery, name):
    before, after, res = battery[name]
    check_refused(name, res.returncode, res.stdout, res.stderr, before, after)


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_in_process(tmp_path, monkeypatch, capsys, name):
    from mca_cli.cli import main

    folder = tmp_path / name
    _prepare(folder, CASES[name][0])
    before = listing(folder)
    monkeypatch.chdir(folder)
    capsys.readouterr()
    rc = main(_argv(CASES[name][1]))
    captured = capsys.readouterr()
    check_refused(name, rc, captured.out, captured.err, before, listing(folder))


def check_refused(name, rc, out, err, before, after):
    fragments = CASES[name][2]
    assert rc == 2, (rc, err, out)
    assert "Traceback" not in err and "internal error" not in err, err
    assert err.endswith("\n") and err.count("\n") == 1, f"expected exactly one line on stderr, got {err!r}"
    assert err.startswith("mca: error: ") or err.startswith("mca replay: error: ") \
        or err.startswith("mca compare: error: "), err
    for fragment in fragments:
        assert fragment in err, f"{fragment!r} not in {err!r}"
    assert out == ""
    assert after == before, "files were written or changed"


# --- what must just work -----------------------------------------------------------------

ODD_BUT_FINE = {
    "bom": b"\xef\xbb\xbf" + GOOD.encode(),
    "crlf": GOOD.replace("\n", "\r\n").encode(),
    "bom_crlf": b"\xef\xbb\xbf" + GOOD.replace("\n", "\r\n").encode(),
    "cr_only": GOOD.replace("\n", "\r").encode(),
    "trailing_blank_lines_and_spaces": (HEADER.replace(",", " , ") + rows() + "\n\n  \n").encode(),
    "latin1_in_an_ignored_column": ("time,ax,ay,az,wx,wy,wz,temp°C\n" + rows().replace("\n", ",20°\n")).encode("latin-1"),
    "extra_and_quoted_columns": ('"time","ax","ay","az","wx","wy","wz","note"\n'
                                 + rows().replace("\n", ',"a, b"\n')).encode(),
}


def test_odd_but_valid_files_just_work(tmp_path):
    ref = None
    for name, data in ODD_BUT_FINE.items():
        folder = tmp_path / name
        folder.mkdir()
        (folder / "d.csv").write_bytes(data)
        run = run_mca if name == "bom" else main_in   # one through the real command
        res = run(["replay", "d.csv", "--out", "out", "--no-plots", "--quiet"], cwd=folder)
        assert res.returncode == 0, (name, res.stderr)
        assert res.stderr == ""
        traces = (folder / "out" / "traces.csv").read_bytes()
        ref = ref or traces
        assert traces == ref, f"{name}: different result from the same numbers"


# --- the explicit repairs ----------------------------------------------------------------

def test_repairs_are_explicit_applied_and_recorded(tmp_path):
    text = HEADER + rows(cell=lambda k, j: ("nan" if (j == 1 and 100 <= k < 103) else
                                              "" if (j == 4 and k == 200) else
                                              "1.4900" if (j == 0 and k == 150) else None))
    (tmp_path / "d.csv").write_text(text, encoding="utf-8")
    # without the options: refused, nothing written
    res = main_in(["replay", "d.csv", "--out", "out", "--quiet"], cwd=tmp_path)
    assert res.returncode == 2 and "--repair-nan-gap" in res.stderr and not (tmp_path / "out").exists()
    res = main_in(["replay", "d.csv", "--out", "out", "--quiet", "--repair-nan-gap", "0.05"], cwd=tmp_path)
    assert res.returncode == 2 and "--drop-duplicate-times" in res.stderr and not (tmp_path / "out").exists()
    # with both: the run goes through and the report says what was done
    res = main_in(["replay", "d.csv", "--out", "out", "--quiet", "--no-plots", "--repair-nan-gap", "0.05",
                   "--drop-duplicate-times"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    notes = " | ".join(rep["notes"])
    assert "repair options: --repair-nan-gap 0.05 s, --drop-duplicate-times" in notes
    assert "dropped 1 row(s)" in notes and "file lines 152" in notes
    assert "filled 4 missing value(s) in 2 run(s)" in notes
    md = (tmp_path / "out" / "report.md").read_text()
    assert "--repair-nan-gap" in md and "--drop-duplicate-times" in md


def test_nan_repair_interpolates_linearly(tmp_path):
    from mca_cli.io.drive import read_drive
    from mca_cli.io.repair import Repair

    text = HEADER + rows(cell=lambda k, j: "nan" if (j == 6 and 10 <= k < 14) else
                         (f"{k * 0.1:.4f}" if j == 6 else None))
    (tmp_path / "d.csv").write_text(text, encoding="utf-8")
    d = read_drive(tmp_path / "d.csv", repair=Repair(nan_gap_s=0.05))
    np.testing.assert_allclose(d.omega_radps[:, 2], np.arange(300) * 0.1, atol=1e-9)
    assert any("filled 4 missing value(s) in 1 run(s)" in n for n in d.notes)
    # a gap the option allows but bigger than the limit is refused, naming the run
    with pytest.raises(Exception, match="bridge 0.05 s; expected at most --repair-nan-gap 0.04"):
        read_drive(tmp_path / "d.csv", repair=Repair(nan_gap_s=0.04))


def test_repair_options_reach_compare_and_runin(tmp_path):
    (tmp_path / "d.csv").write_text(NAN_RUN, encoding="utf-8")
    res = main_in(["compare", "d.csv", "--out", "out", "--quiet", "--no-plots", "--repair-nan-gap", "0.2"],
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    comp = json.loads((tmp_path / "out" / "comparison.json").read_text())
    assert any("filled 10 missing value(s)" in n for n in comp["notes"])
    res = main_in(["runin", "d.csv", "--out", "lat.yaml", "--quiet", "--repair-nan-gap", "0.2"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "lat.yaml").exists()


def test_force_params_accepts_another_geometry(tmp_path):
    (tmp_path / "d.csv").write_text(GOOD, encoding="utf-8")
    (tmp_path / "l.yaml").write_text(other_geometry_latched(), encoding="utf-8")
    res = main_in(["replay", "d.csv", "--params", "l.yaml", "--force-params", "--algorithm", "adaptive",
                   "--out", "out", "--quiet", "--no-plots"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["scale_final"] <= 0.7 + 1e-12


def test_nested_out_is_not_left_behind_on_error(tmp_path):
    """A failing run with --out a/b/c creates no a/ or a/b/."""
    res = main_in(["replay", str(ROOT / "sample_drives" / "monza_qss_lap.csv"), "--out", "a/b/c",
                   "--columns", "nosuch", "--quiet", "--no-plots"], cwd=tmp_path)
    assert res.returncode == 2 and "--columns" in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_repair_options_are_recorded_on_a_clean_log_too(tmp_path):
    """The streamed path (clean logs) and the validating reader report the same notes."""
    from mca_cli.cli import main

    log = ROOT / "sample_drives" / "monza_qss_lap.csv"  # 100 Hz, clean: streamed unless a repair is asked
    out = tmp_path / "o"
    assert main(["replay", str(log), "--drop-duplicate-times", "--out", str(out), "-q", "--no-plots"]) == 0
    notes = json.loads((out / "report.json").read_text())["notes"]
    assert any("repair options: --drop-duplicate-times" in n for n in notes)


@pytest.mark.parametrize("written, why", [("1:30", "is a base-60 number in YAML 1.1"),
                                          ("0_6", "groups digits with '_'"), ("1_0.5", "groups digits with '_'"),
                                          ("010", "has a leading zero (an octal number in YAML 1.1)")])
def test_a_yaml_1_1_number_form_is_refused_not_reread(tmp_path, written, why):
    """YAML 1.1 reads 1:30 as 90, 0_6 as 6 and 010 as 8, silently (a geometry's max_velocity of
    1:30 was a 90 m/s actuator in the datasheet): each is one line naming the file and line."""
    (tmp_path / "g.yaml").write_text(geo_with("max_velocity: 0.5 ", f"max_velocity: {written} "))
    got = main_in(["workspace", "--geometry", "g.yaml", "--out", "w"], tmp_path)
    assert got.returncode == 2 and got.stderr.count("\n") == 1, got.stderr
    assert "g.yaml: line " in got.stderr and f"{written} {why}" in got.stderr, got.stderr
    assert not (tmp_path / "w").exists()


@pytest.mark.parametrize("written, value", [("1_000", 1000.0), ("12_500.5", 12500.5), ("1_000_000", 1e6)])
def test_thousands_grouped_as_in_python_are_read_as_written(tmp_path, written, value):
    """1_000 is what it says (YAML 1.1 reads it so too): only other groupings are refused."""
    from mca_cli.config.yamlio import read_yaml_mapping

    (tmp_path / "c.yaml").write_text(f"x: {written}\n")
    assert read_yaml_mapping(tmp_path / "c.yaml") == {"x": value}


@pytest.mark.parametrize("hz", ["0.05", "1e-8", "1e-300"])
def test_a_low_pass_corner_that_removes_the_motion_is_refused(tmp_path, hz):
    """accel.lowpass_hz of 1e-8 made the filter's design singular (an internal error): below
    0.1 Hz a corner is one line naming the key."""
    (tmp_path / "d.csv").write_text(GOOD)
    (tmp_path / "p.yaml").write_text(f"accel: {{x: ax, y: ay, z: az, lowpass_hz: {hz}}}\ngyro: {{x: wx, y: wy, z: wz}}\n")
    got = main_in(["check", "d.csv", "--profile", "p.yaml"], tmp_path)
    assert got.returncode == 2 and got.stderr.count("\n") == 1, got.stderr
    assert "key 'accel.lowpass_hz'" in got.stderr and "expected a corner of at least 0.1 Hz" in got.stderr, got.stderr


def test_a_huge_cell_is_shown_cut(tmp_path):
    """A cell of 500 000 digits (inside the line limit) is named cut to 80 characters: the error
    line echoed it whole, 500 kB on stderr."""
    head, first, *rest = GOOD.splitlines()
    cells = first.split(",")
    (tmp_path / "d.csv").write_text("\n".join([head, ",".join([cells[0], "1" * 500_000, *cells[2:]]), *rest]) + "\n")
    (tmp_path / "e.csv").write_text("\n".join([head, ",".join([cells[0], "x" * 500_000, *cells[2:]]), *rest]) + "\n")
    for name in ("d.csv", "e.csv"):
        got = main_in(["check", name], tmp_path)
        assert got.returncode == 2 and got.stderr.count("\n") == 1 and len(got.stderr) < 400, got.stderr[:300]
        assert "row 2, column 'ax'" in got.stderr and ("'111111" in got.stderr or "'xxxxxx" in got.stderr)


@pytest.mark.parametrize("seed", range(4))
def test_empty_lines_keep_every_row_s_place(tmp_path, monkeypatch, seed):
    """Empty lines ("\\n" and "\\r\\n", runs of them, a block of nothing else) are dropped at numpy's
    speed before the fast parser (16 M of them took 12 s, 1.3 s now): the drive read is the one
    without them, and a row named in an error is still its line in the file."""
    rng = np.random.default_rng(seed)
    body = rows(3000).splitlines()
    bad = int(rng.integers(100, 2900))
    out, where = [HEADER.rstrip("\n")], None
    for k, row in enumerate(body):
        out += [""] * int(rng.choice([0, 0, 0, 1, 3]))
        if k == bad:
            row = row.replace(row.split(",")[0], "0.0001", 1)   # time goes back here
            where = len(out) + 1
        out.append(row)
    out += [""] * int(rng.integers(70000, 200000))   # blocks of nothing else at the end
    nl = "\r\n" if seed % 2 else "\n"
    (tmp_path / "gaps.csv").write_text(nl.join(out) + nl)
    (tmp_path / "plain.csv").write_text(HEADER + "\n".join(body) + "\n")
    # blocks of 64 kB, so that runs of empty lines fill whole blocks; every block the fast parser's
    from mca_cli.io import csv_reader

    monkeypatch.setattr(csv_reader, "READ_BLOCK_BYTES", 64 << 10)
    fast, exact = csv_reader.CsvSource._fast, []
    monkeypatch.setattr(csv_reader.CsvSource, "_exact", lambda self, *a: exact.append(a) or None)
    got = main_in(["check", "gaps.csv"], tmp_path)
    assert got.returncode == 2 and f"gaps.csv: row {where}, column 'time': time goes backwards" in got.stderr, \
        (where, got.stderr)
    assert not exact and fast is csv_reader.CsvSource._fast
    from mca_cli.io.drive import read_drive

    fixed = [r for r in out if r]   # the same log with its bad row restored, empty lines kept
    fixed[bad + 1] = body[bad]
    (tmp_path / "gaps.csv").write_text(nl.join(fixed[:1] + sum(([""] * 2 + [r] for r in fixed[1:]), [])) + nl)
    a, b = read_drive(tmp_path / "gaps.csv"), read_drive(tmp_path / "plain.csv")
    assert np.array_equal(a.time_s, b.time_s) and np.array_equal(a.accel_mps2, b.accel_mps2)


def test_a_100_khz_log_of_rounded_stamps_is_read(tmp_path):
    """A 100 kHz log whose stamps are k·1e-5 s in floating point, late in a long log (here from
    1000 s): most steps are 1e-5 s less 3e-14, and the median's bin ended just below the 1e-5 s
    bound, so the log was refused as too fast (only past 50 M samples from 0 s)."""
    import pandas as pd

    from mca_cli.io.drive import read_drive

    n = 200_000
    t = 1000.0 + np.arange(n) * 1e-5
    assert (np.diff(t) < 1e-5).mean() > 0.5
    pd.DataFrame({"time": t, **{c: np.zeros(n) for c in ("ax", "ay", "az", "wx", "wy", "wz")}}).to_parquet(
        tmp_path / "fast.parquet")
    d = read_drive(tmp_path / "fast.parquet")
    assert d.n == n and abs(d.time_s[-1] - d.time_s[0] - (n - 1) * 1e-5) < 1e-6


@pytest.mark.parametrize("key, value, bound", [("max_acceleration: 5.0", "1e-300", ">= 0.01"),
                                               ("max_velocity: 0.5", "1e-9", ">= 0.001")])
def test_an_actuator_slower_than_any_is_refused(tmp_path, key, value, bound):
    """max_acceleration 1e-300 was accepted, and map generate derived a map from a stopping
    distance of light-years: below 0.01 m/s² (and 1 mm/s) a geometry is one line."""
    name = key.split(":")[0]
    (tmp_path / "g.yaml").write_text(geo_with(key, f"{name}: {value}"))
    got = main_in(["workspace", "--geometry", "g.yaml", "--out", "w"], tmp_path)
    assert got.returncode == 2 and got.stderr.count("\n") == 1, got.stderr
    assert f"key 'actuator.{name}': expected a number {bound}" in got.stderr, got.stderr


def test_compare_s_former_algorithm_option_still_names_what_runs_anyway(tmp_path):
    """`compare --algorithm adaptive` (the former name of --also) ran with a warning; the --also
    refusal must not turn it into an error naming an option that was not typed."""
    (tmp_path / "d.csv").write_text(GOOD)
    got = main_in(["compare", "d.csv", "--algorithm", "adaptive", "--out", "c", "-q", "--no-plots"], tmp_path)
    assert got.returncode == 0 and "compare --algorithm is now --also" in got.stderr, got.stderr
    assert "--also:" not in got.stderr
