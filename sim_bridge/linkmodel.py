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

import math
import random
from dataclasses import dataclass, field

from disomp_mav.geodesy import EARTH_RADIUS_M

__all__ = ["LinkSettings", "LinkModel", "Verdict", "PERFECT"]



@dataclass(frozen=True)
class LinkSettings:
    """How one kind of hop behaves. Probabilities in [0, 1], times in seconds."""

    range_m: float = math.inf
    loss_prob: float = 0.0                 # independent loss
    burst: bool = False                    # Gilbert-Elliott instead of independent loss
    ge_good_to_bad_prob: float = 0.01      # per frame, good -> bad
    ge_bad_to_good_prob: float = 0.25      # per frame, bad -> good
    ge_loss_good_prob: float = 0.0
    ge_loss_bad_prob: float = 1.0
    latency_s: float = 0.0
    jitter_s: float = 0.0                  # uniform in [0, jitter_s] on top of the latency
    bandwidth_Bps: float = math.inf        # bytes per second into the receiving link
    max_queue_s: float = 1.0               # frames that would wait longer are dropped

    def __post_init__(self):
        for name in ("loss_prob", "ge_good_to_bad_prob", "ge_bad_to_good_prob", "ge_loss_good_prob", "ge_loss_bad_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name}: must be in [0, 1], got {v}")
        for name in ("range_m", "latency_s", "jitter_s", "bandwidth_Bps", "max_queue_s"):
            v = getattr(self, name)
            if not v >= 0:  # NaN too
                raise ValueError(f"{name}: must be >= 0, got {v}")
            if math.isinf(v) and name not in ("range_m", "bandwidth_Bps"):  # those two: inf is "no limit"
                raise ValueError(f"{name}: must be finite, got {v}")

    @property
    def long_run_loss(self) -> float:
        """The loss rate these settings give over many frames."""
        if not self.burst:
            return self.loss_prob
        pb = self.ge_good_to_bad_prob / (self.ge_good_to_bad_prob + self.ge_bad_to_good_prob)
        return (1 - pb) * self.ge_loss_good_prob + pb * self.ge_loss_bad_prob


PERFECT = LinkSettings()


@dataclass(frozen=True)
class Verdict:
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

    def remove(self, link: int) -> None:
        self._links.pop(link, None)
        self._perfect.clear()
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
        src, dst = self._links[src_link], self._links[dst_link]
        st = self._settings(src, dst)
        if st is None:
            return Verdict(now_s)
        if src.kind == "onboard" and dst.kind == "onboard" and math.isfinite(st.range_m):
            d = self.distance_m(src.owner, dst.owner)
            if d is None or d > st.range_m:
                return Verdict(None, "range")
        u = self._rng.random()
        if st.burst:
            key = (src_link, dst_link)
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
