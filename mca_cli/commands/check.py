"""`mca check`: a dry run of reading a log — every rule a replay applies, then the log's rate
and regularity, duration, channel ranges and means, levelling and gravity, the sign checks
of docs/input-profiles.md and the warnings. Writes nothing; InputError (exit 2) when the
log would not replay."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mca_cli.commands.common import Outcome
from mca_cli.commands.options import Repair, SetupOptions
from mca_cli.io.log import DriveLog
from mca_cli.io.sources import SPEED_COLUMN
from mca_cli.io.speed_checks import SIGN_CLEAR, SpeedChecks


def check(log: str | Path, *, profile: str | Path | None = None, setup: SetupOptions = SetupOptions(),
          repair: Repair = Repair()) -> Outcome:
    """`mca check`; `Outcome.result` is the CheckResult, its text the details printed. The log
    is read onto the MCA grid of `setup` (its rate_hz, else its washout's)."""
    setup = setup.only("check", "washout", "rate_hz")
    rate = setup.rate_hz if setup.rate_hz is not None else setup.load().washout.rate_hz
    res = check_log(Path(log), profile, repair, rate)
    return Outcome(res, "", details=res.text())


CHANNELS = ("ax", "ay", "az", "wx", "wy", "wz")
UNITS = ("m/s²",) * 3 + ("rad/s",) * 3


@dataclass
class CheckResult:
    """What `mca check` found: the log's time base, channel statistics, sign checks, notes."""

    source: str
    samples: int
    duration_s: float
    mean_rate_hz: float
    dt_min_s: float
    dt_max_s: float
    dt_std_s: float
    mca_rate_hz: float
    resampling: str | None
    channels: dict = field(default_factory=dict)     # name -> (min, max, mean)
    corr_ay_vwz: float | None = None
    corr_ax_dvdt: float | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def warnings(self) -> list[str]:
        """The plausibility warnings among the notes."""
        return [n for n in self.notes if n.startswith("warning:")]

    def text(self) -> str:
        """What `mca check` prints: rate, duration, channel ranges and means, the notes."""
        lines = [f"{self.source}: would replay",
                 f"  samples {self.samples}, duration {self.duration_s:.3f} s",
                 f"  rate {self.mean_rate_hz:.4g} Hz (mean); steps {self.dt_min_s * 1e3:.4g} … "
                 f"{self.dt_max_s * 1e3:.4g} ms, std {self.dt_std_s * 1e3:.3g} ms "
                 f"({'regular' if self.dt_max_s - self.dt_min_s <= 1e-6 * self.duration_s / max(self.samples - 1, 1) else 'irregular'})",
                 f"  MCA grid {self.mca_rate_hz:g} Hz: {self.resampling or 'uniform at that rate, used as is'}",
                 "  channel       min        max       mean"]
        for name, (lo, hi, mean) in self.channels.items():
            unit = dict(zip(CHANNELS, UNITS)).get(name, "m/s")
            lines.append(f"  {name:<6} {lo:10.4g} {hi:10.4g} {mean:10.4g}  [{unit}]")
        reading = [n for n in self.notes if not n.startswith("warning:")]
        lines += [f"  note: {n}" for n in reading]
        if self.corr_ay_vwz is not None or self.corr_ax_dvdt is not None:
            lines.append(f"  sign check corr(ay, v*wz) = {_shown(self.corr_ay_vwz)}: "
                         + sign_verdict(self.corr_ay_vwz, "ay follows v*wz", "one of ay, wz has the wrong sign"))
            lines.append(f"  sign check corr(ax, dv/dt) = {_shown(self.corr_ax_dvdt)}: "
                         + sign_verdict(self.corr_ax_dvdt, "ax follows dv/dt", "ax has the wrong sign"))
        else:
            lines.append(f"  sign checks: no speed channel (a {SPEED_COLUMN} column [m/s] in the default form, or a "
                         "profile's 'speed', gives corr(ay, v*wz) and corr(ax, dv/dt))")
        lines += [f"  {w}" for w in self.warnings]
        return "\n".join(lines)


def sign_verdict(r: float | None, agrees: str, wrong: str) -> str:
    """What a sign check's correlation r says, in words that match its value."""
    if r is None:
        return "undefined (a constant signal, or values beyond the floats), the check cannot tell"
    if r >= SIGN_CLEAR:
        return f"consistent ({agrees}; expected near +1)"
    if r <= -SIGN_CLEAR:
        return f"strongly negative: {wrong}"
    return (f"weak (|r| < {SIGN_CLEAR:g}: too little of the manoeuvre or too much noise for the check to tell; "
            "expected near +1)")


def _shown(r: float | None) -> str:
    return "–" if r is None else f"{r:+.3f}"


def check_log(log: Path, profile=None, repair=None, rate_hz: float = 100.0) -> CheckResult:
    """The dry run of `mca check`: every reading rule, as a replay at rate_hz would apply
    them (InputError when it would not replay), then the log's statistics. Writes nothing.
    Streamed: the sign checks are co-moments (io/speed_checks.py), memory flat in the log's length."""
    from mca_cli.config.profile import as_profile
    from mca_cli.io.rules import ChannelSums

    dl = DriveLog(log, as_profile(profile), repair)
    scan = dl.scan(warn=False)   # its warnings are in the summary
    plan = scan.replay_grid(rate_hz)
    sums = ChannelSums(7)
    step_sum = step_sq = 0.0
    last_t = None
    checks = SpeedChecks(scan) if scan.has_speed else None
    for piece in dl.pieces(scan):
        t = piece.time_s
        dt = np.diff(t if last_t is None else np.concatenate([[last_t], t]))
        step_sum += float(dt.sum())
        step_sq += float((dt * dt).sum())
        last_t = t[-1]
        v = piece.speed_mps if piece.speed_mps is not None else np.zeros(t.size)
        x = np.column_stack([piece.accel_mps2, piece.omega_radps, v])
        sums.add(x)
        if checks is not None:
            checks.push(t, x[:, [0, 1, 5, 6]])
    n_steps = scan.samples - 1
    mean_dt = step_sum / n_steps
    res = CheckResult(dl.src, scan.samples, scan.duration_s, n_steps / scan.duration_s, scan.plan_t[3],
                      scan.plan_t[4], float(np.sqrt(max(step_sq / n_steps - mean_dt ** 2, 0.0))), rate_hz,
                      plan.note(), notes=list(scan.notes))
    names = CHANNELS + ((SPEED_COLUMN,) if scan.has_speed else ())
    res.channels = {n: (float(sums.lo[i]), float(sums.hi[i]), float(sums.mean[i])) for i, n in enumerate(names)}
    if checks is not None:
        checks.finish()
        lo, hi, _ = res.channels[SPEED_COLUMN]
        if max(abs(lo), abs(hi)) > MAX_SPEED_MPS:
            res.notes.append(f"warning: the speed reaches {max(abs(lo), abs(hi)):.4g} m/s, beyond any road or race "
                             f"vehicle (expected at most {MAX_SPEED_MPS:g} m/s; km/h read as m/s is 3.6 times the "
                             "speed: set speed.unit)")
        res.corr_ay_vwz, res.corr_ax_dvdt, warned = checks.results()
        res.notes += warned
    return res


MAX_SPEED_MPS = 150.0   # 540 km/h: above any car's top speed


