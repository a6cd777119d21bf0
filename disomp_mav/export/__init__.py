"""Runs turned into what autopilots, ground stations and map tools take: missions (QGC WPL
110, QGroundControl ``.plan``), maps (GeoJSON, KML), the uploads that carry missions to an
autopilot and check them, and the thinning that makes a path a few waypoints."""
