"""The link model: what of a frame sent from one link arrives at another, and when.

Each link belongs to a UAV (``onboard``, with the UAV's sysid as owner) or to the ground.
Between two links of the same UAV delivery is perfect. Between two UAVs a frame passes
only within ``range_m`` (judged on each UAV's latest GLOBAL_POSITION_INT), survives a loss
draw (independent, or Gilbert-Elliott's two-state bursts), waits ``latency_s`` plus a
uniform jitter, and queues behind the receiving link's bandwidth cap. A link to or from the
ground uses the ground settings (no range). Every draw comes from one seeded generator,
taken in a fixed order, so a lockstep run is reproducible.
"""

from __future__ import annotations

import dataclasses
import math
import random
from dataclasses import dataclass, field
from typing import NamedTuple

from disomp_mav.geodesy import EARTH_RADIUS_M
from disomp_mav.scenario import check_field, field_rows, show, spec_field

__all__ = ["LinkSettings", "LinkModel", "Verdict", "PERFECT", "settings_table"]



_P = {"lo": 0.0, "hi": 1.0}  # a probability
MAX_DELAY_S = 3600.0  # latency, jitter and queueing: an hour is more than any link holds a frame


@dataclass(frozen=True)
class LinkSettings:
    """How one kind of hop behaves: the ``[uav]``, ``[ground]`` and per-endpoint
    ``settings`` tables of a router config (``docs/router.md`` has their table)."""

    range_m: float = spec_field(math.inf, "largest UAV-to-UAV distance a frame crosses (inf: no limit)", lo=0.0, inf_ok=True)
    loss_prob: float = spec_field(0.0, "probability that a frame is lost, independently", **_P)
    burst: bool = spec_field(False, "Gilbert-Elliott bursts (the ge_ fields) instead of independent loss")
    ge_good_to_bad_prob: float = spec_field(0.01, "per frame, the chance the channel turns bad", **_P)
    ge_bad_to_good_prob: float = spec_field(0.25, "per frame, the chance the channel turns good again", **_P)
    ge_loss_good_prob: float = spec_field(0.0, "loss probability while good", **_P)
    ge_loss_bad_prob: float = spec_field(1.0, "loss probability while bad", **_P)
    latency_s: float = spec_field(0.0, "delay of every frame", lo=0.0, hi=MAX_DELAY_S)
    jitter_s: float = spec_field(0.0, "a uniform extra delay in [0, jitter_s] per frame", lo=0.0, hi=MAX_DELAY_S)
    bandwidth_Bps: float = spec_field(math.inf, "bytes per second into the receiving link (inf: no cap)", lo=0.0,
                                      lo_open=True, inf_ok=True)
    max_queue_s: float = spec_field(1.0, "a frame that would wait longer than this behind the bandwidth cap is dropped",
                                    lo=0.0, hi=MAX_DELAY_S)

    def __post_init__(self):
        """ValueError ``field: problem`` for a value outside its range (NaN included)."""
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(v, bool):
                    raise ValueError(f"{f.name}: expected true or false, got {show(v)}")
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"{f.name}: expected a number, got {show(v)}")
            check_field(float(v), f.metadata, f.name)
        if self.burst and self.ge_good_to_bad_prob + self.ge_bad_to_good_prob == 0.0:
            raise ValueError("ge_bad_to_good_prob: with burst, the channel must be able to change state "
                             "(ge_good_to_bad_prob + ge_bad_to_good_prob > 0)")

    @property
    def long_run_loss(self) -> float:
        """The loss rate these settings give over many frames."""
        if not self.burst:
            return self.loss_prob
        pb = self.ge_good_to_bad_prob / (self.ge_good_to_bad_prob + self.ge_bad_to_good_prob)
        return (1 - pb) * self.ge_loss_good_prob + pb * self.ge_loss_bad_prob


PERFECT = LinkSettings()


def settings_table() -> str:
    """The Markdown table of the link settings, as ``docs/router.md`` shows it."""
    rows = ["| table | field | default | range | meaning |", "|---|---|---|---|---|"]
    return "\n".join(rows + field_rows(LinkSettings, "[uav], [ground], settings")) + "\n"


class Verdict(NamedTuple):
    """The fate of one frame on one hop: delivered at ``due_s``, or dropped and why."""

    due_s: float | None
    reason: str = ""  # "range", "loss", "bandwidth" when dropped


@dataclass
class _Endpoint:
    kind: str                 # "onboard" or "ground"
    owner: int | None         # the UAV's sysid, for onboard links
    settings: LinkSettings | None  # this link's own settings, overriding the defaults
    busy_until_s: float = 0.0


@dataclass
class LinkModel:
    uav_settings: LinkSettings = PERFECT
    ground_settings: LinkSettings = PERFECT
    seed: int = 0
    _rng: random.Random = field(init=False)
    _links: dict[int, _Endpoint] = field(default_factory=dict)
    _bad_state: dict[tuple[int, int], bool] = field(default_factory=dict)
    positions: dict[int, tuple[float, float]] = field(default_factory=dict)  # sysid -> (lat, lon) degrees
    _perfect: dict[tuple[int, int], bool] = field(default_factory=dict)
    _hops: dict[tuple[int, int], tuple] = field(default_factory=dict)  # (src, dst) -> (src, dst endpoints, settings)

    def __post_init__(self):
        self._rng = random.Random(self.seed)

    def is_perfect(self, src_link: int, dst_link: int) -> bool:
        """True when every frame crosses this hop at once: no draw, no queue (cached)."""
        key = (src_link, dst_link)
        got = self._perfect.get(key)
        if got is None:
            st = self._settings(self._links[src_link], self._links[dst_link])
            got = self._perfect[key] = st is None or st == PERFECT
        return got

    def add(self, link: int, kind: str, owner: int | None = None, settings: LinkSettings | None = None) -> None:
        if kind not in ("onboard", "ground"):
            raise ValueError(f"link kind must be 'onboard' or 'ground', got {kind!r}")
        if kind == "onboard" and owner is None:
            raise ValueError("an onboard link needs the sysid of the UAV it belongs to")
        self._links[link] = _Endpoint(kind, owner, settings)
        self._perfect.clear()
        self._hops.clear()

    def remove(self, link: int) -> None:
        self._links.pop(link, None)
        self._perfect.clear()
        self._hops.clear()
        for key in [k for k in self._bad_state if link in k]:
            del self._bad_state[key]

    def distance_m(self, a: int, b: int) -> float | None:
        pa, pb = self.positions.get(a), self.positions.get(b)
        if pa is None or pb is None:
            return None
        lat = math.radians((pa[0] + pb[0]) / 2)
        dn = math.radians(pb[0] - pa[0]) * EARTH_RADIUS_M
        de = math.radians(pb[1] - pa[1]) * EARTH_RADIUS_M * math.cos(lat)
        return math.hypot(dn, de)

    def _settings(self, src: _Endpoint, dst: _Endpoint) -> LinkSettings | None:
        """None: a perfect hop inside one UAV."""
        if src.kind == "onboard" and dst.kind == "onboard" and src.owner == dst.owner:
            return None
        default = self.uav_settings if src.kind == "onboard" and dst.kind == "onboard" else self.ground_settings
        return dst.settings or src.settings or default

    def judge(self, src_link: int, dst_link: int, size_bytes: int, now_s: float) -> Verdict:
        key = (src_link, dst_link)
        hop = self._hops.get(key)
        if hop is None:
            src, dst = self._links[src_link], self._links[dst_link]
            st = self._settings(src, dst)
            ranged = st is not None and src.kind == "onboard" and dst.kind == "onboard" and math.isfinite(st.range_m)
            hop = self._hops[key] = (src, dst, st, ranged)
        src, dst, st, ranged = hop
        if st is None:
            return Verdict(now_s)
        if ranged:
            d = self.distance_m(src.owner, dst.owner)
            if d is None or d > st.range_m:
                return Verdict(None, "range")
        u = self._rng.random()
        if st.burst:
            bad = self._bad_state.get(key, False)
            flip = self._rng.random()
            bad = (flip >= st.ge_bad_to_good_prob) if bad else (flip < st.ge_good_to_bad_prob)
            self._bad_state[key] = bad
            lost = u < (st.ge_loss_bad_prob if bad else st.ge_loss_good_prob)
        else:
            lost = u < st.loss_prob
        if lost:
            return Verdict(None, "loss")
        jitter = self._rng.random() * st.jitter_s if st.jitter_s > 0 else 0.0
        due = now_s + st.latency_s + jitter
        if math.isfinite(st.bandwidth_Bps):
            start = max(due, dst.busy_until_s)
            if start - due > st.max_queue_s:
                return Verdict(None, "bandwidth")
            dst.busy_until_s = start + size_bytes / st.bandwidth_Bps
            due = dst.busy_until_s
        return Verdict(due)
