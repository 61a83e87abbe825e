"""The plant's link frames in helisnake's pole frame (y up the pole axis), for the recording.

The kinematic plant keeps them in that frame already; the twin's MuJoCo world has
the pole along z, so its link bodies are turned back with TO_WORLD's inverse.
Before the twin's robot is released (held "in the hands") it has no pose: None.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from helisnake.model.helix import LinkFrames
from helisnake.sim.plant_hook import PlantHook


def plant_frames(plant: Any) -> LinkFrames | None:
    """Link frames of the plant behind a simulated port (sim.port.SimulatedPort.plant)."""
    if isinstance(plant, PlantHook):
        return plant.plant.frames()
    from helisnake.sim.physics.mjcf import Names  # mujoco is loaded when a twin exists
    from helisnake.sim.physics.twin import TO_WORLD, Twin

    if not isinstance(plant, Twin) or plant.released_at is None:
        return None
    m, d = plant.model, plant.data
    ids = [m.body(Names.link(i)).id for i in range(plant.robot.links)]
    to_pole = TO_WORLD.T
    rotations = np.einsum("ij,kjl->kil", to_pole, d.xmat[ids].reshape(-1, 3, 3))
    return LinkFrames(rotations=rotations, midpoints=d.xpos[ids] @ to_pole.T)
