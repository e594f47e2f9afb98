"""Where Eclipse SUMO is installed (extra ``sim``): used by the simulator (``sim/``) and by the
OpenDRIVE map reader (``io/maps/opendrive.py``, through ``netconvert``)."""

from __future__ import annotations

import os
from pathlib import Path


class SumoUnavailable(RuntimeError):
    """The optional SUMO packages are not installed."""


def sumo_home() -> Path:
    """The SUMO installation of the ``eclipse-sumo`` wheel (or ``$SUMO_HOME``)."""
    try:
        import sumo  # the eclipse-sumo wheel

        return Path(sumo.SUMO_HOME)
    except ImportError:
        env = os.environ.get("SUMO_HOME")
        if env and (Path(env) / "bin").is_dir():
            return Path(env)
    raise SumoUnavailable(
        "SUMO is not installed: pip install 'roadwatch[sim]' (eclipse-sumo, libsumo 1.28)"
    )
