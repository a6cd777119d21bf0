"""The composition root: the MAVLink router and its link model, the world, the SITL drivers
and launcher, and the ``disomp`` command. The only package that imports all three.

The router core (``router.Router``) has no sockets and no clock; ``linkmodel`` decides what
crosses between links; ``world`` is the ground truth as a MAVLink core. The names below are
imported when first used, so that starting the command costs nothing it does not run.
"""

__all__ = ["LinkModel", "LinkSettings", "LinkStats", "Router"]

_FROM = {"LinkModel": "linkmodel", "LinkSettings": "linkmodel", "LinkStats": "router", "Router": "router"}


def __getattr__(name: str):
    if name in _FROM:
        import importlib

        return getattr(importlib.import_module(f".{_FROM[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
