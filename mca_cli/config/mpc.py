"""Model-predictive cueing's settings (docs/mpc.md): the `mpc` section of a washout YAML, validated
into a frozen MpcConfig. The preview (`preview_s`, `preview_error_mps2_per_s`) is usually set
per run (`--preview`, `--preview-error`), which replaces the file's values."""

from __future__ import annotations

from dataclasses import dataclass

from mca_cli.config.yamlio import Keys

CONTROLLER_RATE_RANGE_HZ = (20.0, 100.0)


@dataclass(frozen=True)
class MpcConfig:
    """The model-predictive cueing's settings (the washout's `mpc` section, docs/optimal.md)."""

    controller_rate_hz: float = 50.0     # one QP per controller step; the output rate is the MCA rate
    horizon_s: float = 4.0               # how far each plan looks ahead [s]
    blocks_per_level: int = 2            # move blocking: this many intervals of 1, 2, 4, … controller steps ...
    max_block_s: float = 0.4             # ... up to this length [s], repeated to the horizon
    prediction_decay_s: float = 0.0      # beyond the preview the sustained level decays toward zero so fast [s]; 0: the horizon
    prediction_level_filter: bool = True  # the deviation from a causally estimated level decays in a step (docs/mpc.md);
                                          # false: the last known sample decays with prediction_decay_s
    neutral_pull_m: float = 0.25         # the plan is drawn toward neutral: (position / this)² per second [m] ...
    neutral_pull_rad: float = 0.5        # ... and (angle / this)² [rad]
    length_margin_m: float = 0.006       # the QP keeps this from each stroke limit ...
    length_margin_growth_m_per_s: float = 0.004   # ... plus this per second of lead (docs/mpc.md)
    velocity_margin: float = 0.03        # ... and this share of max_velocity (the exact check: the limits)
    preview_s: float = 0.0               # that much of the future known to the controller [s]; 0: causal
    preview_error_mps2_per_s: float = 0.0   # the preview's error grows this much per second of lead [m/s² per s]
    preview_error_correlation_s: float = 1.0   # the error's correlation time [s]
    seed: int = 0                        # the preview error's random seed
    hf_channel: bool = True              # an output-rate high-frequency channel on top of the plan (core/mpc_hf.py):
                                         # road drives at preview 0 gain much, racetrack laps lose 1–2 % (docs/mpc.md)
    hf_cutoff_hz: float = 2.0            # its washout's cut-off (third order: the residual's slow part never reaches it)
    hf_stroke_share: float = 0.005       # its excursion, this share of the stroke, reserved in the plan's stroke ...
    hf_velocity_share: float = 0.04     # ... and its leg velocity, this share of max_velocity


DEFAULT_MPC = MpcConfig()


def mpc_from_keys(k: Keys) -> MpcConfig:
    """The `mpc` section (Keys of it) validated; InputError naming the file and key otherwise."""
    d = DEFAULT_MPC
    lo, hi = CONTROLLER_RATE_RANGE_HZ
    blocks = k.number("blocks_per_level", d.blocks_per_level, lo=1, hi=50)
    if blocks != int(blocks):
        raise k.error("blocks_per_level", f"expected a whole number, got {blocks:g}")
    seed = k.number("seed", d.seed, nonnegative=True)
    if seed != int(seed):
        raise k.error("seed", f"expected a whole number >= 0, got {seed:g}")
    cfg = MpcConfig(
        controller_rate_hz=k.number("controller_rate_hz", d.controller_rate_hz, lo=lo, hi=hi),
        horizon_s=k.number("horizon_s", d.horizon_s, lo=0.2, hi=30.0),
        blocks_per_level=int(blocks),
        max_block_s=k.number("max_block_s", d.max_block_s, lo=0.01, hi=5.0),
        prediction_decay_s=k.number("prediction_decay_s", d.prediction_decay_s, nonnegative=True),
        prediction_level_filter=k.boolean("prediction_level_filter", d.prediction_level_filter),
        neutral_pull_m=k.number("neutral_pull_m", d.neutral_pull_m, positive=True),
        neutral_pull_rad=k.number("neutral_pull_rad", d.neutral_pull_rad, positive=True),
        length_margin_m=k.number("length_margin_m", d.length_margin_m, nonnegative=True, hi=0.1),
        length_margin_growth_m_per_s=k.number("length_margin_growth_m_per_s", d.length_margin_growth_m_per_s,
                                              nonnegative=True, hi=0.1),
        velocity_margin=k.number("velocity_margin", d.velocity_margin, nonnegative=True, hi=0.5),
        preview_s=k.number("preview_s", d.preview_s, nonnegative=True, hi=30.0),
        preview_error_mps2_per_s=k.number("preview_error_mps2_per_s", d.preview_error_mps2_per_s, nonnegative=True),
        preview_error_correlation_s=k.number("preview_error_correlation_s", d.preview_error_correlation_s,
                                             positive=True),
        seed=int(seed),
        hf_channel=k.boolean("hf_channel", d.hf_channel),
        hf_cutoff_hz=k.number("hf_cutoff_hz", d.hf_cutoff_hz, lo=0.5, hi=20.0),
        hf_stroke_share=k.number("hf_stroke_share", d.hf_stroke_share, nonnegative=True, hi=0.05),
        hf_velocity_share=k.number("hf_velocity_share", d.hf_velocity_share, nonnegative=True, hi=0.3),
    )
    if cfg.preview_s > cfg.horizon_s:
        raise k.error("preview_s", f"{cfg.preview_s:g} s is beyond horizon_s {cfg.horizon_s:g} s, and a plan sees "
                      "no further (expected at most horizon_s)")
    k.reject_unknown()
    return cfg


def mpc_to_mapping(cfg: MpcConfig) -> dict:
    """The YAML form of the section (inverse of mpc_from_keys)."""
    return {name: getattr(cfg, name) for name in MpcConfig.__dataclass_fields__}
