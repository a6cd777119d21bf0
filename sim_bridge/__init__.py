"""The composition root: the MAVLink router and its link model, the world, the SITL drivers
and launcher, and the ``disomp`` command. The only package that imports all three.

The router core (``router.Router``) has no sockets and no clock; ``linkmodel`` decides what
crosses between links; ``world`` is the ground truth as a MAVLink core.
"""

from .linkmodel import LinkModel, LinkSettings
from .router import LinkStats, Router

__all__ = ["LinkModel", "LinkSettings", "LinkStats", "Router"]
