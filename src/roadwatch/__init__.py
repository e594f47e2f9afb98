"""roadwatch: accident and incident detection on highways from roadside sensor trajectories."""

from roadwatch.errors import InputError
from roadwatch.events import Event
from roadwatch.recording import Recording

__all__ = ["Event", "InputError", "Recording"]
__version__ = "0.1.0"
