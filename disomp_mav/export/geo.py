"""A run as a map: GeoJSON (RFC 7946) and KML 2.2, for QGIS, Google Earth and the web.

Both hold the same features: each UAV's flown path and its mission waypoints, each threat as
a circle (a polygon of ``CIRCLE_VERTICES``), each target's track, and each detection and
destruction where the target was at that step. GeoJSON follows RFC 7946: WGS84
longitude-latitude order, exterior rings counter-clockwise (the right-hand rule), no
``crs`` member, coordinates to 7 decimals (about a centimetre).
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

from ..geodesy import LocalFrame
from .run_dir import RunData

__all__ = ["CIRCLE_VERTICES", "run_geojson", "run_kml"]

CIRCLE_VERTICES = 72
_DIGITS = 7


def _frame(run: RunData) -> LocalFrame:
    return LocalFrame(run.scenario.area.origin_lat_deg, run.scenario.area.origin_lon_deg)


def _lonlat(frame: LocalFrame, x: float, y: float) -> list[float]:
    lat, lon = frame.to_global(x, y)
    return [round(lon, _DIGITS), round(lat, _DIGITS)]


def _circle(frame: LocalFrame, x: float, y: float, r: float) -> list[list[float]]:
    """A closed counter-clockwise ring of the circle (x, y, r), in [lon, lat]."""
    ring = [_lonlat(frame, x + r * math.cos(a), y + r * math.sin(a))
            for a in (2.0 * math.pi * k / CIRCLE_VERTICES for k in range(CIRCLE_VERTICES))]
    return ring + [ring[0]]


def _target_at(run: RunData, target: int, step: int) -> tuple[float, float] | None:
    track = run.targets.get(target)
    if not track:
        return None
    best = min(track, key=lambda r: abs(r[0] - step))
    return best[2], best[3]


def _features(run: RunData, waypoints: dict[int, list[tuple[float, float]]]):
    """(kind, geometry type, [lon, lat] coordinates, properties) of every feature."""
    frame = _frame(run)
    sc = run.scenario
    alt = sc.area.origin_alt_m + sc.uav_model.cruise_alt_m
    for uav, rows in sorted(run.paths.items()):
        yield ("uav_path", "LineString", [_lonlat(frame, x, y) for _, _, x, y in rows],
               {"uav": uav, "first_step": rows[0][0], "last_step": rows[-1][0], "alt_m_amsl": alt})
        if uav in waypoints:
            yield ("uav_waypoints", "LineString", [_lonlat(frame, x, y) for x, y in waypoints[uav]],
                   {"uav": uav, "waypoints": len(waypoints[uav]), "alt_m_amsl": alt})
    for t in sc.threat:
        yield ("threat", "Polygon", [_circle(frame, t.x_m, t.y_m, t.radius_m)],
               {"threat": t.id, "radius_m": t.radius_m, "keep_out_m": t.radius_m * sc.uav_model.threat_margin_ratio})
    for tid, rows in sorted(run.targets.items()):
        coords = [_lonlat(frame, x, y) for _, _, x, y in rows]
        if len(coords) == 1:
            coords = coords * 2  # a LineString needs two positions: a target that never moved
        yield ("target_track", "LineString", coords, {"target": tid, "first_step": rows[0][0], "last_step": rows[-1][0]})
    for e in run.events:
        try:
            step, target = int(e["step"]), int(e["target"])
        except (KeyError, TypeError, ValueError):
            continue
        where = _target_at(run, target, step)
        if where is None:
            continue
        yield (str(e.get("kind", "event")), "Point", _lonlat(frame, *where),
               {k: e[k] for k in ("step", "t_s", "uav", "target") if k in e})


def run_geojson(run: RunData, waypoints: dict[int, list[tuple[float, float]]] | None = None) -> str:
    """The run as a GeoJSON FeatureCollection (text); ``waypoints``: uav -> local metres."""
    features = [{"type": "Feature", "geometry": {"type": gtype, "coordinates": coords},
                 "properties": {"kind": kind, **props}}
                for kind, gtype, coords, props in _features(run, waypoints or {})]
    sc = run.scenario
    doc = {"type": "FeatureCollection", "name": f"{sc.name} / {run.summary.get('planner', '?')} seed "
           f"{run.summary.get('seed', '?')}", "features": features}
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"


_KML_NS = "http://www.opengis.net/kml/2.2"
_STYLES = {"uav_path": "ff0000ff", "uav_waypoints": "ffff00ff", "threat": "7f0000ff", "target_track": "ff000000",
           "detected": "ff00ffff", "destroyed": "ff0000ff"}


def run_kml(run: RunData, waypoints: dict[int, list[tuple[float, float]]] | None = None) -> str:
    """The run as a KML 2.2 document (text); the same features as :func:`run_geojson`."""
    ET.register_namespace("", _KML_NS)
    q = lambda tag: f"{{{_KML_NS}}}{tag}"  # noqa: E731
    kml = ET.Element(q("kml"))
    doc = ET.SubElement(kml, q("Document"))
    sc = run.scenario
    ET.SubElement(doc, q("name")).text = f"{sc.name} / {run.summary.get('planner', '?')} seed {run.summary.get('seed', '?')}"
    for kind, color in _STYLES.items():
        style = ET.SubElement(doc, q("Style"), id=kind)
        if kind == "threat":
            ET.SubElement(ET.SubElement(style, q("PolyStyle")), q("color")).text = color
        elif kind in ("detected", "destroyed"):
            ET.SubElement(ET.SubElement(style, q("IconStyle")), q("color")).text = color
        else:
            line = ET.SubElement(style, q("LineStyle"))
            ET.SubElement(line, q("color")).text = color
            ET.SubElement(line, q("width")).text = "2"
    folders: dict[str, ET.Element] = {}

    def text(coords) -> str:
        return " ".join(f"{lon},{lat}" for lon, lat in coords)

    for kind, gtype, coords, props in _features(run, waypoints or {}):
        folder = folders.get(kind)
        if folder is None:
            folder = folders[kind] = ET.SubElement(doc, q("Folder"))
            ET.SubElement(folder, q("name")).text = kind
        pm = ET.SubElement(folder, q("Placemark"))
        label = next((f"{k} {props[k]}" for k in ("uav", "threat", "target") if k in props), kind)
        ET.SubElement(pm, q("name")).text = f"{kind.replace('_', ' ')}: {label}"
        ET.SubElement(pm, q("styleUrl")).text = f"#{kind}"
        ext = ET.SubElement(pm, q("ExtendedData"))
        for k, v in props.items():
            ET.SubElement(ET.SubElement(ext, q("Data"), name=k), q("value")).text = str(v)
        if gtype == "Point":
            ET.SubElement(ET.SubElement(pm, q("Point")), q("coordinates")).text = text([coords])
        elif gtype == "LineString":
            ET.SubElement(ET.SubElement(pm, q("LineString")), q("coordinates")).text = text(coords)
        else:
            ring = ET.SubElement(ET.SubElement(ET.SubElement(pm, q("Polygon")), q("outerBoundaryIs")), q("LinearRing"))
            ET.SubElement(ring, q("coordinates")).text = text(coords[0])
    ET.indent(kml)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(kml, encoding="unicode") + "\n"

