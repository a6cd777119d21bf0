"""The shared MAVLink plumbing: framing, tlogs, addresses, links, clocks and identities.

No MAVLink core of ours opens a socket or reads a clock; these are what their drivers use.
"""

from .clock import Pacer
from .framing import MESSAGE_INFO, Frame, Framer, peek_msgid
from .ids import AUTOPILOT_COMPID, CAMERA_COMPID, GCS_SYSID, PLANNER_COMPID, VIRTUAL_EPOCH_US, WORLD_SYSID
from .links import LinkError, SerialLink, TcpClientLink, TcpServerLink, UdpLink, open_link
from .tlog import TlogWriter, iter_tlog, read_tlog
from .url import URL_HELP, Url, UrlError, parse_url

__all__ = [
    "AUTOPILOT_COMPID",
    "CAMERA_COMPID",
    "GCS_SYSID",
    "LinkError",
    "MESSAGE_INFO",
    "PLANNER_COMPID",
    "Pacer",
    "Frame",
    "Framer",
    "SerialLink",
    "TcpClientLink",
    "TcpServerLink",
    "TlogWriter",
    "UdpLink",
    "URL_HELP",
    "Url",
    "UrlError",
    "VIRTUAL_EPOCH_US",
    "WORLD_SYSID",
    "iter_tlog",
    "open_link",
    "parse_url",
    "peek_msgid",
    "read_tlog",
]
