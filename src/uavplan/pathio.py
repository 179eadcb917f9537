"""Reading and writing paths as CSV files."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .errors import WaypointFileError
from .files import require_input_file
from .terrain import Terrain

FloatArray = NDArray[np.float64]


def read_waypoint_csv(path: str | os.PathLike[str], terrain: Terrain) -> list[tuple[int, FloatArray]]:
    """Read ``path,x,y,z`` rows (z above ground) into [(path id, (n, 3) waypoints)] in order of first appearance."""
    p = require_input_file(path, "waypoint file", WaypointFileError)
    try:
        return _parse_waypoint_csv(p, terrain)
    except UnicodeDecodeError as exc:
        raise WaypointFileError(f"{p}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None


def _parse_waypoint_csv(p: Path, terrain: Terrain) -> list[tuple[int, FloatArray]]:
    groups: dict[int, list[tuple[float, float, float]]] = {}
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or [h.strip().lower() for h in header] != ["path", "x", "y", "z"]:
            raise WaypointFileError(f"{p}: the first line must be the header 'path,x,y,z', got {header!r}")
        for line_no, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != 4:
                raise WaypointFileError(f"{p}: line {line_no}: expected 4 values (path,x,y,z), got {len(row)}")
            try:
                pid = int(row[0])
            except ValueError:
                raise WaypointFileError(f"{p}: line {line_no}: path id {row[0]!r} is not an integer") from None
            values = []
            for name, cell in zip(("x", "y", "z"), row[1:], strict=True):
                try:
                    v = float(cell)
                except ValueError:
                    v = math.nan
                if not math.isfinite(v):
                    raise WaypointFileError(
                        f"{p}: line {line_no} (path {pid}): {name} = {cell!r} is not a finite number"
                    )
                values.append(v)
            x, y, z = values
            if not bool(terrain.contains(x, y)):
                raise WaypointFileError(
                    f"{p}: line {line_no} (path {pid}): waypoint ({x:g}, {y:g}) is off the map "
                    f"(x in [1, {terrain.width}], y in [1, {terrain.height}])"
                )
            groups.setdefault(pid, []).append((x, y, z))
    if not groups:
        raise WaypointFileError(f"{p}: no waypoints after the header")
    return [(pid, np.array(rows, dtype=np.float64)) for pid, rows in groups.items()]


def write_path_csv(path: str | os.PathLike[str], points: FloatArray, terrain: Terrain) -> None:
    """Write every point of a path (start, waypoints, goal) as ``x,y,z,z_abs`` (z above ground).

    Floats are written with ``repr`` (the shortest text that reads back to the same double), so a
    path read back scores exactly as planned: six decimals turned skimming paths into collisions.
    """
    pts = np.asarray(points, dtype=np.float64)
    ground = terrain.height_at(pts[:, 0], pts[:, 1], check=False)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["x", "y", "z", "z_abs"])
        for (x, y, z), g in zip(pts, ground, strict=True):
            writer.writerow([repr(float(v)) for v in (x, y, z, z + g)])
