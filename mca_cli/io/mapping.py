"""The profile's mapping of source columns onto the vehicle channels, chunk by chunk: units,
signs, scales, time derivatives and unwrapped angles, then the earth-frame or mount rotation
and the range rules (docs/input-profiles.md)."""

from __future__ import annotations

import numpy as np

from mca_cli.conventions import G, base_from_platform
from mca_cli.config.profile import ANGLE_UNITS
from mca_cli.io import rules
from mca_cli.io.frames import earth_to_vehicle
from mca_cli.io.sources import ACCEL_AXES, DEFAULT_COLUMNS, RATE_AXES, SPEED_COLUMN


class Mapper:
    """Source columns -> sensor-frame channels: unit, sign, scale, time derivative (central
    differences as np.gradient over the whole log, to the bit: rows are held back one row so
    that each has both neighbours), an angle unwrapped with its correction carried; then the
    earth-frame or mount rotation and the range rules."""

    def __init__(self, profile, group_key: dict, src: str):
        self.p, self.src = profile, src
        self.notes: list[str] = []
        self.angle_units = ANGLE_UNITS
        if profile is None:
            self.specs = []
            self.lag = False
        else:
            self.specs = list(profile.specs())
            self.key = {s.key: (group_key[s.file], s.column) for s in self.specs}
            self.lag = any(s.differentiate for s in self.specs)
        self.unwrap: dict[str, tuple[float, float]] = {}
        self.held = None      # (t, cols, lines) of the rows held back (lag)
        self.mount = None
        if profile is not None and any(profile.mount_rad):
            self.mount = base_from_platform(*profile.mount_rad)[0]   # vehicle <- logger
        self.first = True
        self.up_sum, self.up_n = 0.0, 0      # earth-frame vertical specific force, for the gravity check

    def _values(self, cols) -> dict[str, np.ndarray]:
        out = {}
        for s in self.specs:
            v = cols[self.key[s.key]] * s.gain
            if s.differentiate and s.unit in self.angle_units:
                v = self._unwrapped(s.key, v)
            out[s.key] = v
        return out

    def _unwrapped(self, key, v):
        if not v.size:
            return v
        last, carry = self.unwrap.get(key, (v[0], 0.0))
        p = np.concatenate([[last], v])
        dd = np.diff(p)
        ddmod = np.mod(dd + np.pi, 2 * np.pi) - np.pi
        ddmod[(ddmod == -np.pi) & (dd > 0)] = np.pi
        corr = ddmod - dd
        corr[np.abs(dd) < np.pi] = 0
        cum = np.cumsum(np.concatenate([[carry], corr]))[1:]
        self.unwrap[key] = (v[-1], cum[-1])
        return v + cum

    def push(self, t, cols, lines):
        """Rows (t, {(file, column): values}, lines) → (t, accel, omega, speed or None, lines) in
        the vehicle frame; a row that needs the next one for its derivative is held back."""
        if self.p is None:
            key = next(iter(cols))[0]
            acc = np.column_stack([cols[(key, c)] for c in ACCEL_AXES])
            om = np.column_stack([cols[(key, c)] for c in RATE_AXES])
            rules.check_range(acc, om, lines, self.src, [f"column '{c}'" for c in DEFAULT_COLUMNS[1:]])
            yield t, acc, om, cols.get((key, SPEED_COLUMN)), lines
            return
        vals = self._values(cols)
        if not self.lag:
            yield self._finish_rows(t, vals, {}, lines)
            return
        if self.held is not None:
            ht, hv, hl, hist = self.held
            t = np.concatenate([ht, t])
            vals = {k: np.concatenate([hv[k], v]) for k, v in vals.items()}
            lines = np.concatenate([hl, lines])
        else:
            hist = None
        # hist: the row before the window (t, values), for the first row's neighbour
        wt = t if hist is None else np.concatenate([hist[0], t])
        off = 0 if hist is None else 1
        if wt.size < 2 or t.size < 2 and hist is None:
            self.held = (t, vals, lines, hist)
            return
        grads = {}
        for s in self.specs:
            if s.differentiate:
                wv = vals[s.key] if hist is None else np.concatenate([hist[1][s.key], vals[s.key]])
                grads[s.key] = np.gradient(wv, wt)[off:]
        # emit all but the last row (it needs the next one); keep it and the one before
        m = t.size - 1
        self.held = (t[m:], {k: v[m:] for k, v in vals.items()}, lines[m:],
                     (t[m - 1:m] if m >= 1 else hist[0], {k: (v[m - 1:m] if m >= 1 else hist[1][k]) for k, v in vals.items()}))
        if m:
            yield self._finish_rows(t[:m], {k: v[:m] for k, v in vals.items()}, {k: g[:m] for k, g in grads.items()},
                                    lines[:m])

    def finish(self):
        """The rows held back, at the end of the log."""
        if self.p is None or not self.lag or self.held is None:
            return
        t, vals, lines, hist = self.held
        self.held = None
        if hist is None:
            return
        grads = {}
        for s in self.specs:
            if s.differentiate:
                grads[s.key] = np.gradient(np.concatenate([hist[1][s.key], vals[s.key]]),
                                           np.concatenate([hist[0], t]))[1:]
        yield self._finish_rows(t, vals, grads, lines)

    def _finish_rows(self, t, vals, grads, lines):
        p = self.p
        n = t.size
        if self.first:
            self.first = False
            for s in self.specs:
                if s.differentiate:
                    self.notes.append(f"{_channel_name(s)} = {'-' if s.sign < 0 else ''}d/dt of column "
                                      f"'{s.column}' [{s.unit}] (central differences)")
            missing = [name for specs, group in ((p.accel, ACCEL_AXES), (p.gyro, RATE_AXES))
                       for name, spec in zip(group, specs) if spec is None]
            if missing:
                self.notes.append(f"no {', '.join(missing)} channel in the log: set to 0")
            if self.mount is not None:
                r, pi, y = np.degrees(p.mount_rad)
                self.notes.append(f"mount rotation roll {r:g}, pitch {pi:g}, yaw {y:g} deg (logger -> vehicle)")
            if p.frame == "earth":
                o = p.orientation
                how = (f"heading column '{o.heading.column}' ({o.convention})" if o.heading is not None
                       else "quaternion columns " + ", ".join(f"'{q.column}'" for q in o.quaternion))
                self.notes.append(f"earth-frame input rotated into the vehicle frame by the {how}")
        acc = np.zeros((n, 3))
        om = np.zeros((n, 3))
        for out, specs in ((acc, p.accel), (om, p.gyro)):
            for i, s in enumerate(specs):
                if s is not None:
                    out[:, i] = grads[s.key] if s.differentiate else vals[s.key]
        speed = None
        if p.speed is not None:
            speed = grads[p.speed.key] if p.speed.differentiate else vals[p.speed.key]
        if p.frame == "earth":
            if p.gravity_included:   # gravity is along the earth's z: removed before the rotation
                self.up_sum += float(acc[:, 2].sum())
                self.up_n += n
                acc[:, 2] -= G
            rot = earth_to_vehicle(p.orientation, vals, self.src)
            acc = np.einsum("nji,nj->ni", rot, acc)   # R^T a: vehicle <- earth
            om = np.einsum("nji,nj->ni", rot, om)
        elif self.mount is not None:
            acc = acc @ self.mount.T
            om = om @ self.mount.T
        places = [f"column '{s.column}' ({s.key})" if s else f"channel {nm}"
                  for s, nm in zip((*p.accel, *p.gyro), (*ACCEL_AXES, *RATE_AXES))]
        rules.check_range(acc, om, lines, self.src, places)
        return t, acc, om, speed, lines


def _channel_name(s) -> str:
    group, axis = s.key.split(".")[0], s.key.split(".")[-1]
    if group == "speed":
        return "speed"
    return {"accel": "a", "gyro": "w"}.get(group, "") + axis
