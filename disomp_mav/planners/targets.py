"""Targets as an agent knows them: its tracks of what it saw, where a target comes out of a
keep-out, the target it chooses and the parallel-approach heading that intercepts it."""

from __future__ import annotations

import math
from dataclasses import dataclass


from ..paper.attack import pa_heading
from ..geometry import heading_to
from .observation import Observation, TargetSighting


WAIT_MAX_STEPS = 100  # a target inside a keep-out is waited for when it comes out within this many steps


@dataclass
class _Track:
    """A target as this agent last saw it."""

    sighting: TargetSighting
    step: int

    def at(self, step: int, step_s: float) -> tuple[float, float]:
        s = self.sighting
        ahead = (step - self.step) * s.speed_mps * step_s
        h = math.radians(s.heading_deg)
        return s.x_m + ahead * math.cos(h), s.y_m + ahead * math.sin(h)


class TargetChoice:
    """Target choice and interception as the Agent uses them (it reads the agent's knowledge)."""

    def _inside(self, x: float, y: float) -> bool:
        return any(math.hypot(x - c.x_m, y - c.y_m) < c.radius_m for c in self.know.keepouts.values())

    def _passage(self, tr: _Track, from_s: float) -> tuple[float, float] | None:
        """The first stretch of the track, ``from_s`` metres on from its sighting or later,
        that lies inside keep-outs: (entry, exit) in metres along it; None if none."""
        s0 = tr.sighting
        h = math.radians(s0.heading_deg)
        ux, uy = math.cos(h), math.sin(h)
        spans = []
        for c in self.know.keepouts.values():
            fx, fy = s0.x_m - c.x_m, s0.y_m - c.y_m
            b = fx * ux + fy * uy
            disc = b * b - (fx * fx + fy * fy - c.radius_m * c.radius_m)
            if disc > 0.0:
                root = math.sqrt(disc)
                a, z = -b - root, -b + root
                if z > from_s:
                    spans.append((max(a, from_s), z))
        if not spans:
            return None
        spans.sort()
        enter, leave = spans[0]
        for a, z in spans[1:]:  # overlapping keep-outs make one stretch
            if a <= leave:
                leave = max(leave, z)
        return enter, leave

    def _exit(self, tr: _Track, step: int) -> tuple[int, float, float] | None:
        """For a target predicted inside a keep-out at ``step``: the first step at which its
        straight track has left the keep-outs, and where it is then; None when it leaves the
        area first or does not move."""
        s0 = tr.sighting
        v = s0.speed_mps * self.sc.uav_model.step_s  # metres per step
        if v <= 0.0:
            return None
        span = self._passage(tr, (step - tr.step) * v)
        if span is None:
            return None
        k = tr.step + math.ceil(span[1] / v + 1e-9)
        x, y = tr.at(k, self.sc.uav_model.step_s)
        if not (0.0 <= x <= self.sc.area.width_m and 0.0 <= y <= self.sc.area.height_m) or self._inside(x, y):
            return None
        return k, x, y

    def _aim(self, tid: int, step: int) -> tuple[float, float, bool]:
        """Where to go for target ``tid``: its predicted position, or, while it is inside a
        keep-out, where its track will leave it (True)."""
        tr = self.know.tracks[tid]
        tx, ty = tr.at(step, self.sc.uav_model.step_s)
        if self._inside(tx, ty):
            out = self._exit(tr, step)
            if out is not None:
                return out[1], out[2], True
        return tx, ty, False

    def _age(self, tr: _Track, step: int) -> float:
        """Steps since the target was last where a sensor could see it: since its sighting,
        less the steps its track spent inside keep-outs (no sensor looks there)."""
        v = tr.sighting.speed_mps * self.sc.uav_model.step_s
        age = step - tr.step
        if v <= 0.0 or not self.know.keepouts:
            return age
        span = self._passage(tr, 0.0)
        if span is None:
            return age
        hidden = (min(span[1], age * v) - min(span[0], age * v)) / v
        return age - max(0.0, hidden)

    def _choose_target(self, obs: Observation) -> int | None:
        """Keep the current target while it is valid; else the best unclaimed one. A target
        inside a keep-out stays a target while its track is predicted to leave the keep-out
        within ``WAIT_MAX_STEPS``: the UAV waits for it where it comes out, and the time it
        would wait counts as distance."""
        k, step = self.know, obs.step
        step_s = self.sc.uav_model.step_s
        valid = {}
        for tid, tr in k.tracks.items():
            if tid in k.destroyed:
                continue
            tx, ty = tr.at(step, step_s)
            wait_m = 0.0
            if self._inside(tx, ty):
                out = self._exit(tr, step)
                if out is None or out[0] - step > WAIT_MAX_STEPS:
                    continue  # it cannot be reached, or not soon
                tx, ty = out[1], out[2]
                wait_m = (out[0] - step) * self._d
            elif self._age(tr, step) > self._track_timeout:
                continue
            dist = math.hypot(tx - obs.x_m, ty - obs.y_m)
            claim = k.claims.get(tid)
            if claim is not None and claim.uav != self.id and step - claim.step <= self._track_timeout:
                if (claim.cost_m, claim.uav) < (dist, self.id):
                    continue
            valid[tid] = tr.sighting.value / (max(dist, wait_m) + self._d)
        if self._target in valid:
            return self._target
        if not valid:
            return None
        return max(valid, key=lambda t: (valid[t], -t))

    def _attack_heading(self, obs: Observation, tid: int) -> tuple[float, tuple[float, float]]:
        tr = self.know.tracks[tid]
        ax, ay, waiting = self._aim(tid, obs.step)
        if waiting:  # it is inside a keep-out: go where it will come out
            return heading_to(obs.x_m, obs.y_m, ax, ay), (ax, ay)
        cmd = pa_heading(obs.x_m, obs.y_m, self.sc.uav_model.speed_mps, ax, ay, tr.sighting.heading_deg, tr.sighting.speed_mps)
        return cmd.heading_deg, (ax, ay)
