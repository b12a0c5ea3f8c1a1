"""Compressed logs read as the plain file would (docs/input-profiles.md) — byte for byte the same
traces and report, in replay, check and convert, through CSV and Parquet — and a compression
mca does not read named; the road-car plausibility warnings (docs/errors.md) against window
means computed here."""

from __future__ import annotations

import bz2
import gzip
import json
import lzma
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import zstandard

from mca_cli.cli import main
from mca_cli.io import rules

ROOT = Path(__file__).resolve().parents[1]
HIGHWAY = ROOT / "sample_drives" / "comma2k19_highway.csv"
SHORT = ROOT / "sample_drives" / "racekeeper_mettet_r8.csv"
RAW = ROOT / "tests" / "data" / "raw" / "racekeeper_mettet_r8" / "sample_output.csv"
RAW_PROFILE = ROOT / "configs" / "profiles" / "racekeeper_mettet_r8.yaml"

WRITERS = {".gz": lambda b: gzip.compress(b),
           # two streams or frames, as an appended log has (xz: with the format's stream padding between)
           ".bz2": lambda b: bz2.compress(b[: len(b) // 2]) + bz2.compress(b[len(b) // 2:]),
           ".xz": lambda b: lzma.compress(b[: len(b) // 2]) + b"\0" * 4 + lzma.compress(b[len(b) // 2:]),
           ".zst": lambda b: (zstandard.ZstdCompressor().compress(b[: len(b) // 2])
                              + zstandard.ZstdCompressor().compress(b[len(b) // 2:]))}


def compressed(src: Path, folder: Path, suffix: str) -> Path:
    out = folder / (src.name + suffix)
    out.write_bytes(WRITERS[suffix](src.read_bytes()))
    return out


def _without_drive_name(report: dict) -> dict:
    """report.json without the drive's file name (which says .gz where the file is .gz)."""
    return {**report, "inputs": {k: v for k, v in report["inputs"].items() if k != "drive"}}


@pytest.mark.parametrize("suffix", [".gz", ".bz2", ".xz", ".zst"])
def test_a_compressed_log_replays_exactly_like_the_plain_file(tmp_path, suffix):
    plain_out, packed_out = tmp_path / "plain", tmp_path / "packed"
    packed = compressed(SHORT, tmp_path, suffix)
    for log, out in ((SHORT, plain_out), (packed, packed_out)):
        assert main(["replay", str(log), "--out", str(out), "--no-plots", "--no-html", "-q"]) == 0
    assert (packed_out / "traces.csv").read_bytes() == (plain_out / "traces.csv").read_bytes()
    a, b = (json.loads((o / "report.json").read_text()) for o in (plain_out, packed_out))
    assert b["inputs"]["drive"] == packed.name
    assert _without_drive_name(a) == _without_drive_name(b)


def test_check_and_convert_read_a_compressed_raw_log(tmp_path, capsys):
    texts = []
    for log in (RAW, *(compressed(RAW, tmp_path, suffix) for suffix in WRITERS)):
        assert main(["check", str(log), "--profile", str(RAW_PROFILE)]) == 0
        texts.append(capsys.readouterr().out.replace(log.name, "LOG"))
    assert all(t == texts[0] for t in texts[1:])
    packed = tmp_path / (RAW.name + ".gz")
    for log, out in ((RAW, tmp_path / "a.csv"), (packed, tmp_path / "b.csv")):
        assert main(["convert", str(log), "--profile", str(RAW_PROFILE), "--out", str(out)]) == 0
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_compressed_parquet_log_reads_as_the_plain_one(tmp_path):
    from mca_cli.io.drive import read_drive

    assert main(["convert", str(RAW), "--profile", str(RAW_PROFILE), "--out", str(tmp_path / "d.parquet")]) == 0
    packed = compressed(tmp_path / "d.parquet", tmp_path, ".zst")
    a, b = read_drive(tmp_path / "d.parquet"), read_drive(packed)
    np.testing.assert_array_equal(a.accel_mps2, b.accel_mps2)
    np.testing.assert_array_equal(a.time_s, b.time_s)


def test_a_folder_holds_its_compressed_logs(tmp_path):
    from mca_cli.config.drivelist import drive_specs, log_suffix

    shutil.copy(HIGHWAY, tmp_path / "a.csv")
    compressed(HIGHWAY, tmp_path, ".xz")
    (tmp_path / "notes.gz").write_bytes(gzip.compress(b"x"))
    assert [s.log.name for s in drive_specs([tmp_path])] == ["a.csv", HIGHWAY.name + ".xz"]
    assert log_suffix(Path("lap.CSV.GZ")) == ".csv" and log_suffix(Path("lap.parquet")) == ".parquet"


@pytest.mark.parametrize("content, name, says", [
    (b"\x04\x22\x4d\x18" + b"0" * 40, "d.csv.lz4", "compressed with lz4, which mca does not read"),
    (None, "d.zip", "compressed with zip, which mca does not read"),
    (b"time,ax\n0,0\n", "d.csv.gz", "named .gz but not gzip-compressed"),
    ("truncated", "d.csv.gz", "gzip data is corrupt or truncated"),
    # zstandard's stream reader ends quietly inside a frame: a cut file, and a logger's stream
    # flushed at a row and never finished, would replay in part
    ("truncated", "d.csv.zst", "zstd data is corrupt or truncated (the file ends inside a block of frame 1"),
    # bytes after the last stream that are not a stream: refused, not dropped (a damaged appended log)
    ("trailing", "d.csv.bz2", "bzip2 stream ends at byte"), ("trailing", "d.csv.xz", "xz stream ends at byte"),
    ("truncated", "d.csv.bz2", "the file ends inside a bzip2 stream"),
    ("second cut", "d.csv.bz2", "the file ends inside a bzip2 stream"),
    ("second cut", "d.csv.xz", "the file ends inside an xz stream's header"),
    ("odd padding", "d.csv.xz", "followed by 3 zero bytes, not a whole stream padding"),
    ("unfinished", "d.csv.zst", "zstd data is corrupt or truncated (the file ends inside frame 1"),
])
def test_a_compression_mca_does_not_read_is_named(tmp_path, capsys, content, name, says):
    path = tmp_path / name
    if content is None:
        import zipfile

        with zipfile.ZipFile(path, "w") as z:
            z.write(HIGHWAY, HIGHWAY.name)
    elif content == "truncated" and name.endswith(".gz"):
        path.write_bytes(gzip.compress(HIGHWAY.read_bytes())[:20_000])
    elif content == "truncated" and name.endswith(".bz2"):
        path.write_bytes(bz2.compress(HIGHWAY.read_bytes())[:20_000])
    elif content == "second cut":   # an appended log whose copy stopped in its second stream (xz: in its header)
        data = HIGHWAY.read_bytes()
        pack = bz2.compress if name.endswith(".bz2") else lzma.compress
        second = pack(data[len(data) // 2:])
        path.write_bytes(pack(data[: len(data) // 2]) + (second[:-30] if name.endswith(".bz2") else second[:4]))
    elif content == "odd padding":
        path.write_bytes(lzma.compress(HIGHWAY.read_bytes()) + b"\0" * 3)
    elif content == "trailing":
        pack = bz2.compress if name.endswith(".bz2") else lzma.compress
        path.write_bytes(pack(HIGHWAY.read_bytes()) + b"t_s,ax\n1,2\n")
    elif content == "truncated":
        packed = zstandard.ZstdCompressor().compress(HIGHWAY.read_bytes())
        path.write_bytes(packed[: int(0.99 * len(packed))])
    elif content == "unfinished":
        data = HIGHWAY.read_bytes()
        stream = zstandard.ZstdCompressor().compressobj()
        path.write_bytes(stream.compress(data[: data.index(b"\n", len(data) // 2) + 1])
                         + stream.flush(zstandard.COMPRESSOBJ_FLUSH_BLOCK))
    else:
        path.write_bytes(content)
    out = tmp_path / "o"
    assert main(["replay", str(path), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1 and "Traceback" not in err
    # a compression not read names the four read; a damaged file of one of them names its own
    assert "gzip (.gz), bzip2 (.bz2), xz (.xz) and zstd (.zst)" in err or any(
        f"{kind} data is corrupt or truncated" in err or f"not {kind}-compressed" in err
        for kind in ("gzip", "bzip2", "xz", "zstd"))
    assert not out.exists()


# --- plausibility: a road car's body ------------------------------------------------------------

def _window_means(t, x, width):
    """The 0.25 s windows' means, computed with pandas (an independent grouping)."""
    return pd.DataFrame(x).groupby(np.floor(t / width).astype(int)).mean()


def test_road_car_windows_equal_an_independent_grouping_whatever_the_chunks():
    rng = np.random.default_rng(5)
    n, rate = 12_000, 200.0
    t = np.arange(n) / rate + 0.013
    x = np.column_stack([rng.normal(0, 9, n), rng.normal(0, 9, n), rng.normal(0, 6, n),
                         rng.normal(0, 0.8, n), rng.normal(0, 0.6, n), rng.normal(0, 1.5, n)])
    body = rules.RoadCarBody()
    cuts = np.sort(rng.choice(np.arange(1, n), 30, replace=False))
    for a, b in zip([0, *cuts], [*cuts, n]):
        body.add(t[a:b], x[a:b])
    warnings = {w.split(":")[1].strip().removeprefix("channel "): w for w in body.warnings()}
    m = _window_means(t, x, rules.BODY_WINDOW_S)
    values = {"ax, ay": np.hypot(m[0], m[1]), "az": m[2].abs(), "wx": m[3].abs(), "wy": m[4].abs(), "wz": m[5].abs()}
    for chan, _, lim, unit, to_unit, _ in rules.RoadCarBody.CHECKS:
        v = values[chan]
        beyond = int((v > lim).sum())
        if beyond:
            k = int(v.idxmax())
            w = warnings[chan]
            assert f"{v.max() * to_unit:.4g} {unit} (0.25 s mean) at t = {k * rules.BODY_WINDOW_S:.6g} s" in w
            assert f"({beyond} window(s) beyond)" in w
        else:
            assert chan not in warnings


def test_the_bounds_are_the_derivations_of_docs_errors():
    g = 9.80665
    assert rules.ROAD_HORIZONTAL_MPS2 == pytest.approx(1.5 * g)
    assert rules.ROAD_VERTICAL_MPS2 == pytest.approx(0.1 * (2 * np.pi * 1.5) ** 2)
    assert np.degrees(rules.ROAD_ROLL_RADPS) == pytest.approx(6.0 * 2 * np.pi * 1.5)
    assert np.degrees(rules.ROAD_PITCH_RADPS) == pytest.approx(4.0 * 2 * np.pi * 1.5)
    # yaw: max over v of min(v / R, μg / v) is reached where v / R = μg / v
    v = np.linspace(0.1, 60, 200_001)
    assert rules.ROAD_YAW_RADPS == pytest.approx(np.max(np.minimum(v / 5.0, 1.5 * g / v)), rel=1e-5)


def test_a_loose_phone_warns_with_channel_and_time_and_a_road_drive_does_not(tmp_path, capsys):
    rate = 100.0
    t = np.arange(0, 30, 1 / rate)
    a = np.zeros((t.size, 3))
    w = np.zeros((t.size, 3))
    rattle = (t >= 12.5) & (t < 13.0)                 # a loose phone: 70 deg/s of roll for 0.5 s
    w[rattle, 0] = np.radians(70.0)
    a[:, 0] = 1.0 * np.sin(0.3 * t)
    log = tmp_path / "phone.csv"
    pd.DataFrame({"time": t, "ax": a[:, 0], "ay": a[:, 1], "az": a[:, 2], "wx": w[:, 0], "wy": w[:, 1],
                  "wz": w[:, 2]}).to_csv(log, index=False)
    assert main(["check", str(log)]) == 0
    out, err = capsys.readouterr()
    assert "roll rate" not in err, "check says a warning once, in its summary"
    line = next(ln for ln in out.splitlines() if "roll rate" in ln)
    assert "channel wx: roll rate 70 deg/s (0.25 s mean) at t = 12.5 s (2 window(s) beyond)" in line
    assert "56.5 deg/s" in line and "ax, ay" not in out
    assert main(["check", str(HIGHWAY)]) == 0
    assert "road car" not in capsys.readouterr().out


# --- the speed channel, one name -----------------------------------------------------------------

def test_the_speed_convert_writes_is_the_one_check_reads(tmp_path, capsys):
    out = tmp_path / "d.csv"
    assert main(["convert", str(RAW), "--profile", str(RAW_PROFILE), "--out", str(out)]) == 0
    assert out.read_text().splitlines()[0] == "time,ax,ay,az,wx,wy,wz,speed_mps"
    capsys.readouterr()
    for log in (out, SHORT):   # convert's output, and a sample drive (its own speed_mps column)
        assert main(["check", str(log)]) == 0
        text = capsys.readouterr().out
        assert "no speed channel" not in text and "sign check corr(ay, v*wz) = +" in text
        assert "speed_mps" in text
    raw = pd.read_csv(RAW)
    conv = pd.read_csv(out)
    np.testing.assert_allclose(conv["speed_mps"], raw["speed (m/s)"].iloc[: len(conv)], rtol=1e-6)


# --- a raw log without --profile -----------------------------------------------------------------

@pytest.mark.parametrize("name", ["comma2k19_highway", "krp_kart_essay", "racekeeper_mettet_r8"])
def test_a_raw_log_names_the_shipped_profile_that_fits_it(capsys, name):
    log = next((ROOT / "tests" / "data" / "raw" / name).glob("*.csv"))
    assert main(["check", str(log)]) == 2
    err = capsys.readouterr().err
    assert (f"--profile F: the shipped one that fits this log is --profile {name} (configs/profiles/{name}.yaml)"
            in err)
    assert err.count("\n") == 1


def test_a_shipped_profile_is_named_from_any_folder(tmp_path, monkeypatch, capsys):
    """--profile NAME reads the shipped profile of that name from any working folder (the hint's
    own words work as typed); a file of that name there wins; a name that is neither is one line
    that lists the shipped names."""
    log = next((ROOT / "tests" / "data" / "raw" / "krp_kart_essay").glob("*.csv"))
    monkeypatch.chdir(tmp_path)
    assert main(["check", str(log), "--profile", "krp_kart_essay"]) == 0
    assert "krp_kart_essay" in capsys.readouterr().out
    assert main(["check", str(log), "--profile", "krp_kart"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nor the name of a shipped profile (comma2k19_highway, default, " in err, err
    # a replay by name: its report.html hashes the shipped file (it looked for ./krp_kart_essay)
    assert main(["replay", str(log), "--profile", "krp_kart_essay", "--out", "r", "-q", "--no-plots"]) == 0
    assert "krp_kart_essay.yaml" in (tmp_path / "r" / "report.html").read_text()
    (tmp_path / "krp_kart_essay").mkdir()   # a folder of that name here is no profile file
    assert main(["check", str(log), "--profile", "krp_kart_essay"]) == 0
    (tmp_path / "krp_kart_essay").rmdir()
    capsys.readouterr()
    listed = tmp_path / "drives.yaml"   # a drive list names it alike
    listed.write_text(f"drives:\n  - {{log: '{log}', profile: krp_kart_essay}}\n")
    assert main(["batch", str(listed), "--out", str(tmp_path / "b"), "--jobs", "1", "-q", "--no-plots"]) == 0
    # a file of that name here (it does not fit the log, which the shipped one read above): it is read
    (tmp_path / "krp_kart_essay").write_text("accel: {x: {column: nope}}\n")
    assert main(["check", str(log), "--profile", "krp_kart_essay"]) == 2
    assert "no column 'time'" in capsys.readouterr().err


def test_a_header_no_shipped_profile_fits_says_so(tmp_path, capsys):
    log = tmp_path / "x.csv.gz"
    log.write_bytes(gzip.compress(b"stamp,accX,accY\n0,1,2\n0.1,1,2\n"))
    assert main(["check", str(log)]) == 2
    assert "none of the shipped profiles fits this header: write one, docs/input-profiles.md" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["xlsx", "xls", "ods"])
def test_a_spreadsheet_is_named_with_what_to_do(tmp_path, capsys, kind):
    """An Excel or OpenDocument workbook (a zip, or an OLE2 file, inside) is named as a spreadsheet
    with the way out (save the sheet as CSV), not as a zip to decompress or a text that is not UTF-8."""
    import zipfile

    path = tmp_path / f"lap.{kind}"
    if kind == "xls":
        path.write_bytes(b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1" + bytes(504))
    else:
        with zipfile.ZipFile(path, "w") as z:
            if kind == "ods":
                z.writestr("mimetype", "application/vnd.oasis.opendocument.spreadsheet")
                z.writestr("content.xml", "<x/>")
            else:
                z.writestr("[Content_Types].xml", "<x/>")
                z.writestr("xl/workbook.xml", "<w/>")
    out = tmp_path / "o"
    assert main(["replay", str(path), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"lap.{kind}: is an " in err and "save the sheet with the log as CSV" in err and err.count("\n") == 1
    assert not out.exists()


def test_a_zstd_frame_of_a_window_beyond_the_decoder_s_limit_says_so(tmp_path, capsys):
    """`zstd --long=31` of a stream (no content size): a 2 GiB window, which the decoder refuses
    to allocate; named as that and what to do, not as corrupt data."""
    import io

    import zstandard

    data = ("time,ax,ay,az,wx,wy,wz\n" + "".join(f"{k / 100:.2f},0,0,0,0,0,0\n" for k in range(500))).encode()
    params = zstandard.ZstdCompressionParameters.from_level(3, window_log=31, enable_ldm=True, write_content_size=False)
    buf = io.BytesIO()
    with zstandard.ZstdCompressor(compression_params=params).stream_writer(buf, closefd=False) as w:
        w.write(data)
    log = tmp_path / "long.csv.zst"
    log.write_bytes(buf.getvalue())
    assert main(["check", str(log)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "zstd frame made with a window larger than mca decodes" in err, err
    assert "corrupt" not in err and "zstd -d --long=31" in err
