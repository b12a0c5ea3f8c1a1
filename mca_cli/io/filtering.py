"""The profile's input low-pass (`accel.lowpass_hz`, `gyro.lowpass_hz`): a Butterworth filter
over chunks, and the check of its corner against the log's rate (docs/input-profiles.md)."""

from __future__ import annotations

import numpy as np

from mca_cli.errors import InputError


class LowPass:
    """Butterworth low-pass over chunks with its state carried (scipy.signal's zi), started in
    the steady state of the first sample so that a constant input passes unchanged."""

    def __init__(self, hz: float, rate_hz: float, order: int):
        from scipy.signal import butter

        self.sos = butter(order, hz, fs=rate_hz, output="sos")
        self.zi = None

    def push(self, x: np.ndarray) -> np.ndarray:
        """The next rows (n, k) filtered, the state carried to the next call."""
        from scipy.signal import sosfilt, sosfilt_zi

        if not x.shape[0]:
            return x
        if self.zi is None:
            self.zi = sosfilt_zi(self.sos)[:, :, None] * x[0][None, None, :]
        y, self.zi = sosfilt(self.sos, x, axis=0, zi=self.zi)
        return y


def check_lowpass(p, scan) -> None:
    """The profile's corners below the log's Nyquist frequency; a note for each filter."""
    rate = 1.0 / scan.mean_step_s
    for hz, group in zip(p.lowpass_hz, ("accel", "gyro")):
        if hz is not None:
            if hz >= 0.5 * rate:
                raise InputError(p.source, f"key '{group}.lowpass_hz'",
                                 f"{hz:g} Hz is at or above the log's Nyquist frequency {0.5 * rate:.4g} Hz "
                                 f"(expected a corner below half the log's rate {rate:.4g} Hz)")
            scan.notes.append(f"{group} low-passed: Butterworth order {p.lowpass_order} at {hz:g} Hz "
                              f"(the log's mean rate {rate:.4g} Hz; state carried across chunks)")
