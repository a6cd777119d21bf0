"""JSBSim fixed-wing vehicles with an ArduPlane-like MAVLink face (issue 3). Nothing public yet."""

__all__: list[str] = []
