"""Geofence as PX4's ``navigator/geofence``: uploaded inclusion/exclusion polygons and circles
plus the GF_MAX_HOR_DIST / GF_MAX_VER_DIST limits around home, and the breach action GF_ACTION.

Everything in the world ENU frame (metres from home); the MAVLink layer converts the fence
items' latitude/longitude. Altitudes of fence items are ignored, as PX4 does for polygons.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from voliro_sim.flight.params import ParameterStore
from voliro_sim.physics.layout import FloatArray


class FenceAction(IntEnum):
    """GF_ACTION values (PX4 geofence_params.c)."""

    NONE = 0
    WARNING = 1
    HOLD = 2
    RETURN = 3
    TERMINATE = 4
    LAND = 5


@dataclass(frozen=True)
class Circle:
    x_m: float
    y_m: float
    radius_m: float

    def contains(self, x: float, y: float) -> bool:
        return math.hypot(x - self.x_m, y - self.y_m) <= self.radius_m


@dataclass(frozen=True)
class Fence:
    """Polygons as (n, 2) ENU vertex arrays (n >= 3), circles by centre and radius."""

    inclusion_polygons: tuple[FloatArray, ...] = ()
    exclusion_polygons: tuple[FloatArray, ...] = ()
    inclusion_circles: tuple[Circle, ...] = ()
    exclusion_circles: tuple[Circle, ...] = ()

    @property
    def empty(self) -> bool:
        return not (self.inclusion_polygons or self.exclusion_polygons
                    or self.inclusion_circles or self.exclusion_circles)

    def violation(self, x: float, y: float) -> str | None:
        """Why the point breaks the uploaded fence (PX4: inside one inclusion area if there
        are any, and outside every exclusion area), or None."""
        if self.empty:  # the usual case, checked every control period
            return None
        inclusions = len(self.inclusion_polygons) + len(self.inclusion_circles)
        if inclusions and not (any(_inside(p, x, y) for p in self.inclusion_polygons)
                               or any(c.contains(x, y) for c in self.inclusion_circles)):
            return "outside the inclusion fence"
        if any(_inside(p, x, y) for p in self.exclusion_polygons) or any(
                c.contains(x, y) for c in self.exclusion_circles):
            return "inside an exclusion fence"
        return None


def _inside(poly: FloatArray, x: float, y: float) -> bool:
    """Point in polygon by the crossing rule (PX4's insidePolygon)."""
    inside = False
    n = len(poly)
    j = n - 1
    for i in range(n):
        xi, yi = float(poly[i, 0]), float(poly[i, 1])
        xj, yj = float(poly[j, 0]), float(poly[j, 1])
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


def breach(fence: Fence, params: ParameterStore, position_m: FloatArray) -> str | None:
    """The reason the position breaches the geofence, or None."""
    x, y, z = np.asarray(position_m, dtype=np.float64).tolist()
    max_hor = float(params.get("GF_MAX_HOR_DIST"))
    if max_hor > 0.0 and math.hypot(x, y) > max_hor:
        return f"more than {max_hor:g} m from home"
    max_ver = float(params.get("GF_MAX_VER_DIST"))
    if max_ver > 0.0 and z > max_ver:
        return f"more than {max_ver:g} m above home"
    return fence.violation(x, y)
