"""MAVLink router with a link model and tlog recording (issue 4); the world is still to come.

The router core (``router.Router``) has no sockets and no clock; ``framing`` splits byte
streams into MAVLink 1/2 frames, ``linkmodel`` decides what crosses between links, ``tlog``
writes and reads standard tlogs.
"""

from .framing import Frame, Framer
from .linkmodel import LinkModel, LinkSettings
from .router import LinkStats, Router
from .tlog import TlogWriter, read_tlog

__all__ = ["Frame", "Framer", "LinkModel", "LinkSettings", "LinkStats", "Router", "TlogWriter", "read_tlog"]
