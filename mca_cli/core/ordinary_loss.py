"""What the adaptive MCA gives up on ordinary driving, where classical washout needs no help
(docs/algorithm.md, the map derivation's step 6): the share of classical's specific-force RMSE
lost, on the drives of `manoeuvres.ordinary_drives` that classical keeps within the stroke and
max_velocity. The map's derivation holds its candidates to ORDINARY_LOSS where it can.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mca_cli.config.geometry import Geometry
from mca_cli.config.scalemap import ScaleMap
from mca_cli.config.washout import WashoutConfig
from mca_cli.conventions import G
from mca_cli.core.manoeuvres import ordinary_drives

# The most the adaptive MCA may give up of classical's specific-force RMSE on a drive classical
# keeps inside (2 %), and a difference of loss that is no reason to leave the most faithful map.
ORDINARY_LOSS = 0.02
LOSS_TOLERANCE = 0.002


@dataclass(frozen=True)
class OrdinaryDriving:
    """The drives, and classical's specific-force RMSE on each (None where classical leaves a
    limit: the drive is not ordinary for this platform). Classical runs no map and no factor, so
    one set serves every candidate map of a washout and either tilt flag. `order`: the drives'
    indices in the order they are run, the last one to pass a bound first (the next candidate
    mostly passes it on the same drive)."""

    drives: list
    classical_rmse: list
    order: list = field(default_factory=list)


def _sf_rmse(block, acc: np.ndarray) -> float:
    """The specific-force RMSE [m/s²], the mean of x, y and z: f = a + (0, 0, g) against the cue."""
    return float(np.mean(np.sqrt(np.mean((block.sim_f_mps2 - acc - np.array([0.0, 0.0, G])) ** 2, axis=0))))


def ordinary_driving(geometry: Geometry, washout: WashoutConfig, smap: ScaleMap) -> OrdinaryDriving:
    """The ordinary drives at the washout's rate with classical's run of each (`smap` only
    completes the engine: classical does not read it)."""
    from mca_cli.core.engine import Engine, initial_state

    drives = ordinary_drives(washout)
    half, mid, vmax = 0.5 * geometry.stroke_m, geometry.mid_length_m, geometry.max_velocity_mps
    engine = Engine(geometry, washout, smap, adaptive=False)
    rmse = []
    for _, acc, om in drives:
        engine.state = initial_state()
        b = engine.step_block(acc, om)
        inside = np.abs(b.lengths_m - mid).max() <= half and np.abs(b.velocities_mps).max() <= vmax
        rmse.append(_sf_rmse(b, acc) if inside else None)
    return OrdinaryDriving(drives, rmse, [i for i, r in enumerate(rmse) if r is not None])


def ordinary_loss(geometry: Geometry, washout: WashoutConfig, smap: ScaleMap, ordinary: OrdinaryDriving,
                  stop_above: float = float("inf")) -> float | None:
    """The largest share of classical's RMSE that the adaptive MCA with this map gives up on the
    ordinary drives classical keeps inside (negative where it gains; None if there are none).
    Once one passes stop_above, that one's share is returned (the largest is at least that)."""
    from mca_cli.core.engine import Engine, initial_state

    engine = Engine(geometry, washout, smap, adaptive=True)
    worst = None
    for i in list(ordinary.order):
        _, acc, om = ordinary.drives[i]
        engine.state = initial_state()
        loss = _sf_rmse(engine.step_block(acc, om), acc) / ordinary.classical_rmse[i] - 1.0
        worst = loss if worst is None else max(worst, loss)
        if loss > stop_above:
            ordinary.order.remove(i)
            ordinary.order.insert(0, i)
            break
    return worst
