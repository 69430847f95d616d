"""Procedural office floors (issue 24, SPEC §15): how long one takes, and a picture of three.

It generates ``--floors`` floors (seeds 0 .. N-1) with :func:`alcon.world.building.generate_building`,
prints each floor's size, rooms, loops, objects and generation time (wall and this process's CPU
time; the target is at most 1 s a floor), and draws the floors ``--draw`` (default 0 1 2) with
rooms coloured by type, walls black, doors (red, drawn thicker) where a room's cells touch a corridor's, and solid
objects as grey boxes:

    python benchmarks/procedural_buildings.py --floors 50 --out docs/procedural_buildings.png

Needs matplotlib (``pip install 'alcon[viz]'``) only for the picture.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections import Counter
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
from scipy import ndimage

from alcon.world.building import CORRIDOR, OFFICE_TYPES, generate_building
from alcon.world.grid import FREE, OCCUPIED
from alcon.world.workspace import Workspace

TIME_TARGET_S = 1.0
COLOURS: dict[str, tuple[float, float, float]] = {
    CORRIDOR: (0.98, 0.93, 0.75),
    "office": (0.80, 0.88, 0.97),
    "meeting room": (0.75, 0.92, 0.78),
    "kitchen": (0.99, 0.80, 0.70),
    "restroom": (0.86, 0.80, 0.95),
    "storage": (0.85, 0.85, 0.85),
}
DOOR = (0.85, 0.15, 0.10)


def _door_cells(ws: Workspace) -> np.ndarray:
    """Free room cells 4-adjacent to a free corridor cell: the doors' room side."""
    assert ws.room_ids is not None
    is_corr = np.array([False] + [r.type == CORRIDOR for r in ws.rooms])
    ids = np.where(ws.grid.cells == FREE, ws.room_ids, 0)
    corr = is_corr[ids] & (ids > 0)
    room = ~is_corr[ids] & (ids > 0)
    near = np.zeros_like(corr)
    near[1:] |= corr[:-1]
    near[:-1] |= corr[1:]
    near[:, 1:] |= corr[:, :-1]
    near[:, :-1] |= corr[:, 1:]
    out: np.ndarray = room & near
    return out


def _image(ws: Workspace) -> np.ndarray:
    assert ws.room_ids is not None
    palette = np.array([(1.0, 1.0, 1.0)] + [COLOURS[r.type] for r in ws.rooms])
    img = palette[ws.room_ids]
    img[ws.grid.cells == OCCUPIED] = (0.1, 0.1, 0.1)
    objects = ws.object_id_map() >= 0
    img[objects & (ws.grid.cells == OCCUPIED)] = (0.55, 0.55, 0.55)
    # Doors are drawn 0.5 m thick so that they show at this scale.
    img[ndimage.binary_dilation(_door_cells(ws), iterations=2)] = DOOR
    return img


def draw(floors: list[Workspace], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    widths = [ws.grid.frame.size_m[0] for ws in floors]
    heights = [ws.grid.frame.size_m[1] for ws in floors]
    fig_w = 12.0
    fig_h = fig_w * sum(heights) / max(widths) + 1.2 * len(floors) + 0.8
    fig, axes = plt.subplots(len(floors), 1, figsize=(fig_w, fig_h), height_ratios=heights)
    for ax, ws in zip(np.atleast_1d(axes), floors, strict=True):
        w, h = ws.grid.frame.size_m
        ax.imshow(_image(ws), origin="lower", extent=(0, w, 0, h), interpolation="nearest")
        types = Counter(r.type for r in ws.rooms)
        rooms = sum(v for k, v in types.items() if k != CORRIDOR)
        ax.set_title(
            f"{ws.name}: {w - 1:.0f} x {h - 1:.0f} m, {rooms} rooms, {types[CORRIDOR]} corridors, "
            f"{ws.meta['loops']} corridor loops, {len(ws.objects)} objects",
            fontsize=10,
        )
        ax.set_xlim(0, max(widths))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    handles = [Patch(color=COLOURS[t], label=t) for t in (*OFFICE_TYPES, CORRIDOR)]
    handles += [Patch(color=DOOR, label="door"), Patch(color=(0.55, 0.55, 0.55), label="furniture")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--floors", type=int, default=20, help="floors to time, seeds 0 .. N-1 (default 20)")
    ap.add_argument("--draw", type=int, nargs="*", default=[0, 1, 2], help="seeds to draw (default 0 1 2)")
    ap.add_argument("--out", type=Path, default=None, help="PNG of the drawn floors (default: no picture)")
    args = ap.parse_args()
    generate_building(10**6)  # first call pays imports and the numba kernels, not a floor
    wall, cpu = [], []
    print("seed  size (m)      rooms  corridors  loops  objects  wall s  cpu s")
    for seed in range(args.floors):
        t0, c0 = time.perf_counter(), time.process_time()
        ws = generate_building(seed)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        w, h = ws.grid.frame.size_m
        n_corr = sum(r.type == CORRIDOR for r in ws.rooms)
        print(f"{seed:4d}  {w - 1:5.1f} x {h - 1:4.1f}  {len(ws.rooms) - n_corr:5d}  {n_corr:9d}  {ws.meta['loops']:5d}  "
              f"{len(ws.objects):7d}  {wall[-1]:6.3f}  {cpu[-1]:5.3f}")
    if wall:
        print(f"per floor: median {statistics.median(wall):.3f} s wall ({statistics.median(cpu):.3f} s cpu), "
              f"max {max(wall):.3f} s wall ({max(cpu):.3f} s cpu); target <= {TIME_TARGET_S} s")
    if args.out is not None:
        draw([generate_building(s) for s in args.draw], args.out)
        print(f"picture: {args.out}")


if __name__ == "__main__":
    main()
