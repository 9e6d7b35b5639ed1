"""The changed-parameter list of the flight review: a recording's parameter snapshot against
defaults, as Flight Review's "Non-default Parameters" table (RC* and CAL_* left out)."""

from __future__ import annotations

import functools
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path

from voliro_gcs.analysis.review_models import ChangedParameter, Parameters

PX4_DEFAULTS_FILE = Path(__file__).with_name("px4_param_defaults.toml")
PX4_DEFAULTS_SOURCE = "PX4's defaults (px4_param_defaults.toml, from PX4-Autopilot's definitions)"
# Flight Review's tolerance for float parameters (plotted_tables.py).
FLOAT_TOLERANCE = 1e-5
_SKIPPED_PREFIXES = ("RC", "CAL_")


@functools.cache
def px4_defaults() -> dict[str, tuple[float, str]]:
    """name -> (PX4's default, short description) of the bundled definitions."""
    with open(PX4_DEFAULTS_FILE, "rb") as f:
        table = tomllib.load(f)
    return {k: (float(v["default"]), str(v.get("short", ""))) for k, v in table.items()}


def parse_values(texts: Mapping[str, str]) -> dict[str, float]:
    """The metadata ``parameters`` record (values as text) as numbers; non-numbers dropped."""
    out: dict[str, float] = {}
    for name, text in texts.items():
        try:
            value = float(text)
        except ValueError:
            continue
        if math.isfinite(value):
            out[name] = value
    return out


def changed_parameters(
    values: Mapping[str, float],
    defaults: Mapping[str, float],
    source: str,
    descriptions: Mapping[str, str] | None = None,
) -> Parameters:
    """Every parameter of ``values`` whose default is known and differs from it (floats
    within FLOAT_TOLERANCE are equal), sorted by name."""
    described = descriptions or {}
    changed: list[ChangedParameter] = []
    compared = without = 0
    for name in sorted(values):
        if name.startswith(_SKIPPED_PREFIXES):
            continue
        default = defaults.get(name)
        if default is None:
            without += 1
            continue
        compared += 1
        if abs(values[name] - default) > FLOAT_TOLERANCE:
            changed.append(
                ChangedParameter(
                    name=name,
                    value=values[name],
                    default=default,
                    description=described.get(name, ""),
                )
            )
    return Parameters(
        defaults_source=source, changed=changed, compared=compared, without_default=without
    )


def against_px4_defaults(values: Mapping[str, float]) -> Parameters:
    table = px4_defaults()
    return changed_parameters(
        values,
        {k: v[0] for k, v in table.items()},
        PX4_DEFAULTS_SOURCE,
        {k: v[1] for k, v in table.items()},
    )
