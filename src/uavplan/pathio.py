"""Reading and writing paths as CSV files."""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ._optional import numba_module
from .errors import WaypointFileError
from .files import require_input_file
from .world.terrain import Terrain

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class WaypointTable:
    """Paths of a waypoint file as flat arrays: path ``i`` is ``points[starts[i] : starts[i] + counts[i]]``."""

    ids: NDArray[np.int64]  # in order of first appearance
    starts: NDArray[np.int64]
    counts: NDArray[np.int64]
    points: FloatArray  # (rows, 3), z above ground, grouped by path, file order within a path

    def paths(self) -> list[tuple[int, FloatArray]]:
        """[(path id, (n, 3) waypoints)], the form :func:`read_waypoint_csv` returns."""
        return [
            (int(pid), self.points[s : s + c])
            for pid, s, c in zip(self.ids.tolist(), self.starts.tolist(), self.counts.tolist(), strict=True)
        ]


PLAN_PATH_HEADER = ["x", "y", "z", "z_abs"]


def read_waypoint_table(
    path: str | os.PathLike[str],
    terrain: Terrain,
    *,
    start: FloatArray | None = None,
    goal: FloatArray | None = None,
) -> WaypointTable:
    """Read ``path,x,y,z`` rows into a :class:`WaypointTable`; the same values and errors as :func:`read_waypoint_csv`.

    Large files of plain decimal numbers are parsed by a numba kernel (exactly, see ``_csv_numba``);
    anything else, including every malformed file, goes through the line-by-line reader. Given the
    scenario's ``start`` and ``goal``, a plan's own ``path.csv`` (header ``x,y,z,z_abs``) is read too,
    as one path (id 1) without its first and last rows (see :func:`read_plan_path_csv`).
    """
    p = require_input_file(path, "waypoint file", WaypointFileError)
    if start is not None and goal is not None and _header_of(p) == PLAN_PATH_HEADER:
        return _table_of([(1, read_plan_path_csv(p, terrain, start, goal))])
    fast = _read_fast(p, terrain)
    if fast is not None:
        return fast
    return _table_of(read_waypoint_csv(p, terrain))


def _table_of(paths: list[tuple[int, FloatArray]]) -> WaypointTable:
    counts = np.array([wp.shape[0] for _, wp in paths], dtype=np.int64)
    return WaypointTable(
        ids=np.array([pid for pid, _ in paths], dtype=np.int64),
        starts=np.cumsum(counts) - counts,
        counts=counts,
        points=np.concatenate([wp for _, wp in paths]).reshape(-1, 3),
    )


def _read_fast(p: Path, terrain: Terrain) -> WaypointTable | None:
    """The numba reader, or None when the file needs the line-by-line one (or numba is missing)."""
    kernels = numba_module("_csv_numba")
    if kernels is None:
        return None
    data = _bytes_with_sentinel(p)
    first_newline = bytes(data[:4096]).find(b"\n")
    if first_newline < 0:
        return None
    header = bytes(data[:first_newline]).decode("utf-8", errors="replace").strip()
    if [h.strip().lower() for h in header.split(",")] != ["path", "x", "y", "z"]:
        return None
    bounds = np.array([*terrain.x_range, *terrain.y_range], dtype=np.float64)
    status, ids, xyz = kernels.parse_rows(data, first_newline + 1, kernels._POW10, bounds)
    rows = ids.shape[0]
    if status != kernels.OK or rows == 0:
        return None  # the line-by-line reader reads it, or names the first bad line
    run_starts = np.flatnonzero(np.concatenate([[True], ids[1:] != ids[:-1]]))
    run_ids = ids[run_starts]
    if _all_different(run_ids):  # the usual file: each path's rows together
        counts = np.diff(np.append(run_starts, rows)).astype(np.int64)
        return WaypointTable(ids=run_ids, starts=run_starts.astype(np.int64), counts=counts, points=xyz)
    uniq, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    appearance = np.argsort(first, kind="stable")
    rank = np.empty_like(appearance)
    rank[appearance] = np.arange(appearance.shape[0])
    group = rank[inverse]
    order = np.argsort(group, kind="stable")  # rows of a path keep their file order
    counts = np.bincount(group, minlength=uniq.shape[0]).astype(np.int64)
    return WaypointTable(
        ids=uniq[appearance].astype(np.int64),
        starts=np.cumsum(counts) - counts,
        counts=counts,
        points=np.ascontiguousarray(xyz[order]),
    )


def _all_different(ids: NDArray[np.int64]) -> bool:
    """True when no id repeats (at once for increasing ids, the usual order)."""
    if bool(np.all(ids[1:] > ids[:-1])):
        return True
    s = np.sort(ids)
    return bool(np.all(s[1:] != s[:-1]))


def _bytes_with_sentinel(p: Path) -> NDArray[np.uint8]:
    """The file's bytes and one 0 byte after them (which ends every scan of the numba parser)."""
    size = p.stat().st_size
    data = np.empty(size + 1, dtype=np.uint8)
    with p.open("rb") as fh:
        got = fh.readinto(data[:size].data)
    data[got] = 0
    return data[: got + 1]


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
                    f"({terrain.extent_text()})"
                )
            groups.setdefault(pid, []).append((x, y, z))
    if not groups:
        raise WaypointFileError(f"{p}: no waypoints after the header")
    return [(pid, np.array(rows, dtype=np.float64)) for pid, rows in groups.items()]


def _header_of(p: Path) -> list[str]:
    """The first line of a text file split at commas, lower case (empty when unreadable)."""
    with p.open("rb") as fh:
        first = fh.readline(4096)
    return [h.strip().lower() for h in first.decode("utf-8", errors="replace").split(",")]


def read_plan_path_csv(
    path: str | os.PathLike[str], terrain: Terrain, start: FloatArray, goal: FloatArray
) -> FloatArray:
    """Interior waypoints (n, 3) of a plan's ``path.csv`` (``x,y,z,z_abs`` rows from start to goal, z above ground).

    The first and last rows must be the scenario's start and goal (the cost adds them itself), so a
    file read against the wrong scenario is refused rather than scored.
    """
    p = require_input_file(path, "path file", WaypointFileError)
    with p.open(newline="", encoding="utf-8") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    if not rows or [h.strip().lower() for h in rows[0]] != PLAN_PATH_HEADER:
        raise WaypointFileError(f"{p}: the first line must be the header 'x,y,z,z_abs'")
    values = []
    for line_no, row in enumerate(rows[1:], start=2):
        if len(row) != 4:
            raise WaypointFileError(f"{p}: line {line_no}: expected 4 values (x,y,z,z_abs), got {len(row)}")
        try:
            xyz = [float(c) for c in row[:3]]
        except ValueError:
            raise WaypointFileError(f"{p}: line {line_no}: x, y, z must be numbers") from None
        if not all(math.isfinite(v) for v in xyz):
            raise WaypointFileError(f"{p}: line {line_no}: x, y, z must be finite numbers")
        values.append(xyz)
    pts = np.array(values, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] < 3:
        raise WaypointFileError(f"{p}: a path file holds start, at least one waypoint and goal ({pts.shape[0]} rows)")
    for what, row, want in (("first", pts[0], start), ("last", pts[-1], goal)):
        if not np.array_equal(row, np.asarray(want, dtype=np.float64)):
            name = "start" if what == "first" else "goal"
            expected = tuple(np.asarray(want).tolist())
            got = tuple(row.tolist())
            raise WaypointFileError(f"{p}: the {what} row {got} is not the scenario's {name} {expected}")
    terrain.check_on_map(pts[:, 0], pts[:, 1], what=f"{p}: waypoint")
    return pts[1:-1]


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
