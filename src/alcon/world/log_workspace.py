"""A CARMEN laser log as a workspace folder: true map, furnished sidecar and trajectory (SPEC §4.3).

``alcon maps from-log LOG --out DIR`` writes, with ``NAME`` the log's file name less ``.gz`` and
``.log`` (or ``.clf``):

* ``NAME.yaml`` + ``NAME.pgm``: the true map, the log's scans integrated at its corrected poses
  (:mod:`alcon.world.scan_map` with :data:`LOG_SCAN_MAP`) at 0.1 m, unknown where no beam went,
  cropped to the known cells plus :attr:`LogWorkspaceConfig.margin_m` of unknown, origin (0, 0)
  like the shared maps. The map frame is the log's frame shifted by whole cells (no rotation); the
  shift is in the sidecar's ``source``.
* ``NAME.semantics.json``: ``alcon.semantics/1`` with no rooms, furnished as the benchmark furnishes
  a building floor without room types (:func:`alcon.world.furnish.furnish`, seed
  ``furnish_seed`` on the stream :func:`~alcon.world.catalog.furnish_rng` gives ``NAME.yaml``),
  except that no object covers the robot's route: it drove there, so nothing stood there, and the
  route's poses must stay usable as PVPs and starts (SPEC §4.1). The objects are drawn into the PGM,
  and ``"furnished": true`` tells the loader not to furnish the map a second time.
* ``NAME.trajectory.csv`` and ``NAME.scans.npz``: the logged poses in the map frame, the odometry
  poses and times, and the scans (:mod:`alcon.world.trajectory`), for priors that re-integrate them.

The log is read and the map built before anything is written; the files go to a temporary folder
beside ``DIR`` and are moved into it only when all are written, so a refusal leaves nothing behind.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from alcon._io import atomic_write_files
from alcon.errors import AlconError
from alcon.world.carmen import LaserScans, read_carmen_log
from alcon.world.catalog import DEFAULT_FURNISH_SEED, furnish_rng
from alcon.world.furnish import furnish
from alcon.world.grid import RESOLUTION_M, UNKNOWN, Grid, GridFrame
from alcon.world.loader import SEMANTICS_FORMAT, semantics_path
from alcon.world.map_io import grid_to_rosmap, write_ros_map
from alcon.world.scan_map import ScanMapConfig, scan_grid
from alcon.world.trajectory import Trajectory, scans_npz, scans_path, trajectory_csv, trajectory_path
from alcon.world.traversability import ROBOT_RADIUS_M, main_component, traversable_mask
from alcon.world.workspace import Workspace

LOG_SCAN_MAP: ScanMapConfig = ScanMapConfig(usable_range_m=10.0, no_return_clears=False)
"""How a log's scans become its true map [ours]: beams are used up to 10 m, the simulated lidar's
range (SPEC §4.1), where 1° beams lie 0.17 m apart, under two cells, so the free space they clear
has no gaps; farther they only speckle. A SICK's "no return" is skipped: it is as often glass or a
black surface as open space, and clearing it fans free space out of the windows."""

LOG_SUFFIXES: tuple[str, ...] = (".log", ".clf")
"""File name endings (before an optional ``.gz``) dropped to make a workspace's name."""


@dataclass(frozen=True)
class LogWorkspaceConfig:
    """How a log becomes a workspace (module docstring)."""

    scan_map: ScanMapConfig = field(default_factory=lambda: LOG_SCAN_MAP)
    """Scan integration of the true map (:data:`LOG_SCAN_MAP`)."""
    resolution_m: float = RESOLUTION_M
    """Cell size of the map: 0.1 m (SPEC §2)."""
    margin_m: float = 1.0
    """Unknown margin around the known cells, as the shared building floors have (data README §1.6)."""
    route_clear_m: float = 0.3
    """No furniture within this distance of the logged route: more than the robot radius (0.18 m),
    about half the width of the robots these logs were recorded with (0.41-0.54 m)."""
    furnish_seed: int = DEFAULT_FURNISH_SEED
    """Seed of the furniture (the benchmark's default seed)."""


@dataclass(frozen=True)
class LogWorkspaceResult:
    """What :func:`write_log_workspace` wrote."""

    yaml_path: Path
    """The map YAML; the other files lie beside it."""
    files: tuple[Path, ...]
    """Every file written."""
    shape: tuple[int, int]
    """(rows, cols) of the map."""
    resolution_m: float
    """Its cell size (m)."""
    n_scans: int
    """Laser scans in the log."""
    travel_m: float
    """Length of the logged route (m)."""
    n_objects: int
    """Objects the map was furnished with."""
    traversable_m2: float
    """Traversable area of the furnished map (robot centres, main component)."""
    seconds: float
    """Wall time of reading, mapping, furnishing and writing."""

    def describe(self) -> str:
        rows, cols = self.shape
        res = self.resolution_m
        return (f"wrote {self.yaml_path} (+ {', '.join(p.name for p in self.files if p != self.yaml_path)}): "
                f"{cols} x {rows} cells ({cols * res:.1f} x {rows * res:.1f} m), {self.n_scans} scans, "
                f"route {self.travel_m:.0f} m, {self.n_objects} objects, traversable {self.traversable_m2:.0f} m2, "
                f"{self.seconds:.1f} s")


def log_name(path: str | Path) -> str:
    """``intel-corrected.log.gz`` -> ``intel-corrected``."""
    name = Path(path).name
    if name.lower().endswith(".gz"):
        name = name[:-3]
    for suffix in LOG_SUFFIXES:
        if name.lower().endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return name


def _integration_frame(scans: LaserScans, reach_m: float, res: float) -> tuple[GridFrame, tuple[int, int]]:
    """A frame in the log's frame covering every beam, its origin on whole cells; also that
    origin in cells (col, row)."""
    xy = scans.pose_xytheta[:, :2]
    lo = np.floor((xy.min(axis=0) - reach_m) / res).astype(np.int64) - 1
    hi = np.ceil((xy.max(axis=0) + reach_m) / res).astype(np.int64) + 1
    cols, rows = (int(v) for v in hi - lo)
    return GridFrame((rows, cols), res, (float(lo[0] * res), float(lo[1] * res))), (int(lo[0]), int(lo[1]))


def true_map(scans: LaserScans, config: LogWorkspaceConfig = LogWorkspaceConfig()) -> tuple[Grid, tuple[float, float]]:
    """The true map of a log (origin (0, 0)) and the shift (dx, dy) with map = log + shift (m)."""
    res = config.resolution_m
    reach = min(scans.max_range_m, config.scan_map.usable_range_m)
    frame, (c_lo, r_lo) = _integration_frame(scans, reach, res)
    grid = scan_grid(frame, scans.pose_xytheta, scans.ranges_m, scans.beam_angles_rad, scans.max_range_m, config.scan_map)
    known = grid.cells != UNKNOWN
    rows = np.flatnonzero(known.any(axis=1))
    cols = np.flatnonzero(known.any(axis=0))
    if rows.size == 0:
        raise AlconError("no beam of the log reached a cell: every range is 0 or a no-return")
    m = int(math.ceil(config.margin_m / res - 1e-9))
    cells = np.full((rows[-1] - rows[0] + 1 + 2 * m, cols[-1] - cols[0] + 1 + 2 * m), UNKNOWN, dtype=np.uint8)
    cells[m:-m or None, m:-m or None] = grid.cells[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    # the map's cell (0, 0) is the log frame's cell (r_lo + rows[0] - m, c_lo + cols[0] - m)
    shift = (-float((c_lo + cols[0] - m) * res), -float((r_lo + rows[0] - m) * res))
    return Grid.from_cells(cells, res), shift


def route_mask(frame: GridFrame, pose_xy: NDArray[np.float64], clear_m: float) -> NDArray[np.bool_]:
    """Cells whose centre lies within ``clear_m`` of the polyline through ``pose_xy`` ``(n, 2)``."""
    xy = np.asarray(pose_xy, dtype=np.float64).reshape(-1, 2)
    step_m = frame.resolution_m / 2
    seg = np.diff(xy, axis=0)
    counts = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step_m).astype(np.int64))
    first = np.repeat(np.cumsum(counts) - counts, counts)  # index of each sample's segment start
    frac = (np.arange(int(counts.sum())) - first) / np.repeat(counts, counts)
    points = np.concatenate([np.repeat(xy[:-1], counts, axis=0) + np.repeat(seg, counts, axis=0) * frac[:, None], xy[-1:]])
    cells = frame.world_to_cell(points)
    cells = cells[frame.contains(cells)]
    on_route = np.zeros(frame.shape, dtype=bool)
    on_route[cells[:, 0], cells[:, 1]] = True
    if not on_route.any():
        return on_route
    distance_m = ndimage.distance_transform_edt(~on_route) * frame.resolution_m
    near: NDArray[np.bool_] = distance_m <= clear_m + 1e-9
    return near


def _sidecar(ws: Workspace, yaml_name: str) -> bytes:
    objects = [
        {"id": o.id, "label": o.label, "center": [o.center_xy[0], o.center_xy[1]], "size": [o.size_xy[0], o.size_xy[1]],
         "room": o.room, "solid": o.solid}
        for o in ws.objects
    ]
    doc = {"format": SEMANTICS_FORMAT, "map": yaml_name, "source": ws.source, "rooms": [], "room_image": None,
           "objects": objects, "furnished": True}
    return (json.dumps(doc, indent=1) + "\n").encode("utf-8")


def build_log_workspace(
    log_path: str | Path, config: LogWorkspaceConfig = LogWorkspaceConfig()
) -> tuple[Workspace, Trajectory]:
    """The furnished workspace (named ``NAME.yaml``) and trajectory of a log, nothing written."""
    path = Path(log_path)
    scans = read_carmen_log(path)
    name = log_name(path)
    try:
        grid, (dx, dy) = true_map(scans, config)
    except AlconError as err:
        raise AlconError(err.problem, source=path) from None
    pose = scans.pose_xytheta + np.array([dx, dy, 0.0])
    traj = Trajectory(pose_xytheta=pose, odom_xytheta=scans.odom_xytheta, time_s=scans.time_s,
                      ranges_m=scans.ranges_m, beam_angles_rad=scans.beam_angles_rad, max_range_m=scans.max_range_m)
    step_deg = math.degrees(float(np.diff(scans.beam_angles_rad[:2])[0])) if scans.n_beams > 1 else 0.0
    source = (
        f"CARMEN log {path.name} (Radish): {scans.n_scans} laser scans of {scans.n_beams} beams "
        f"({step_deg:.3g} deg apart, max range {scans.max_range_m:g} m) integrated at the logged corrected poses "
        f"as 0.1 m log-odds (alcon.world.scan_map; beams used to {config.scan_map.usable_range_m:g} m, "
        f"no-return beams {'clear' if config.scan_map.no_return_clears else 'skipped'}); "
        f"map x = log x + {dx:.1f} m, map y = log y + {dy:.1f} m, no rotation; "
        f"furnished with seed {config.furnish_seed}, nothing within {config.route_clear_m:g} m of the route; "
        f"trajectory in {name}.trajectory.csv, scans in {name}.scans.npz"
    )
    bare = Workspace(name=f"{name}.yaml", grid=grid, source=source, trajectory=traj)
    keep = route_mask(grid.frame, pose[:, :2], config.route_clear_m)
    ws = furnish(bare, furnish_rng(f"{name}.yaml", config.furnish_seed), keep_clear=keep)
    return ws, traj


def _move_into(tmp: Path, out: Path) -> None:
    """Move the files of ``tmp`` into ``out``: one rename if ``out`` is new, else file by file."""
    if not out.exists():
        mask = os.umask(0o077)  # reading the umask means setting it
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)  # a folder as mkdir makes it, not mkdtemp's private one
        os.rename(tmp, out)
        return
    for f in sorted(tmp.iterdir()):
        os.replace(f, out / f.name)
    tmp.rmdir()


def write_log_workspace(
    log_path: str | Path, out_dir: str | Path, config: LogWorkspaceConfig = LogWorkspaceConfig()
) -> LogWorkspaceResult:
    """Write the workspace folder of a log into ``out_dir`` (module docstring)."""
    t0 = time.perf_counter()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise AlconError("output exists and is not a folder", source=out)
    ws, traj = build_log_workspace(log_path, config)
    name = Path(ws.name).stem
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    except OSError as exc:
        raise AlconError(f"cannot write here ({exc.strerror or exc.__class__.__name__})", source=out) from None
    try:
        yaml_tmp = tmp / f"{name}.yaml"
        write_ros_map(grid_to_rosmap(ws.grid), yaml_tmp)
        atomic_write_files([
            (semantics_path(yaml_tmp), _sidecar(ws, yaml_tmp.name)),
            (trajectory_path(yaml_tmp), trajectory_csv(traj)),
            (scans_path(yaml_tmp), scans_npz(traj)),
        ])
        written = sorted(tmp.iterdir())
        _move_into(tmp, out)
    except OSError as exc:
        raise AlconError(f"cannot write the workspace ({exc.strerror or exc.__class__.__name__})", source=out) from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    yaml_path = out / f"{name}.yaml"
    trav = main_component(traversable_mask(ws.grid, ROBOT_RADIUS_M))
    return LogWorkspaceResult(
        yaml_path=yaml_path,
        files=tuple(out / p.name for p in written),
        shape=ws.grid.shape,
        resolution_m=ws.grid.resolution_m,
        n_scans=traj.n_poses,
        travel_m=float(traj.cumulative_m()[-1]),
        n_objects=len(ws.objects),
        traversable_m2=float(trav.sum() * ws.grid.resolution_m**2),
        seconds=time.perf_counter() - t0,
    )

