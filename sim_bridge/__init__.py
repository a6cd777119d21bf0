"""MAVLink router, link model, tlog recording and the world (issue 4). Nothing public yet."""

__all__: list[str] = []
