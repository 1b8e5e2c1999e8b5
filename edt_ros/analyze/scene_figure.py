"""A picture of what RViz/Foxglove draw from a log: the ``~/markers`` scene in the ``edt_cm`` frame.

    python -m edt_ros.analyze.scene_figure run.mcap scene.png [--times 0 1800 3600 5400]

Reads ``~/markers`` and ``/tf`` with rosbags (types from the log's own
schemas, no ROS), moves the marker points into ``edt_cm`` with the logged
transform (what a viewer with fixed frame ``edt_cm`` does) and draws, at a few
log times, the tether line strip with the colours the message carries and the
two body boxes. The view is the orbit plane: along-track (y of ``edt_cm``,
stretched) across, radial (x, up) upwards.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from edt_ros.topics import topic_names

__all__ = ["plot_scene", "read_scene"]

#: The boxes are a few metres on a 20 km tether: drawn enlarged by this factor (said in the figure).
BOX_ENLARGE = 300.0


def _quat_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion (ROS order x, y, z, w)."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read_scene(path: str | Path, node: str = "/edt_sim") -> dict[int, dict]:
    """``{log time ns: {"markers": MarkerArray, "cm": (origin, rotation)}}`` from a log (rosbags dataclasses)."""
    from rosbags.highlevel import AnyReader

    names = topic_names(node)
    scene: dict[int, dict] = {}
    with AnyReader([Path(path)]) as reader:
        wanted = [c for c in reader.connections if c.topic in (names["markers"], names["tf"])]
        for conn, t_ns, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            entry = scene.setdefault(t_ns, {})
            if conn.topic == names["tf"]:
                for tr in msg.transforms:
                    if tr.child_frame_id == "edt_cm":
                        v, q = tr.transform.translation, tr.transform.rotation
                        entry["cm"] = (np.array([v.x, v.y, v.z]), _quat_matrix(q.x, q.y, q.z, q.w))
            else:
                entry["markers"] = msg
    return {t: e for t, e in scene.items() if "cm" in e and "markers" in e}


def _in_cm(points_eci: np.ndarray, cm) -> np.ndarray:
    origin, R = cm
    return (points_eci - origin) @ R  # rows: R^T (p - o)


def _marker_points(marker) -> np.ndarray:
    """Line strip points in eci: the marker pose applied to its points."""
    p, q = marker.pose.position, marker.pose.orientation
    local = np.array([[pt.x, pt.y, pt.z] for pt in marker.points])
    return np.array([p.x, p.y, p.z]) + local @ _quat_matrix(q.x, q.y, q.z, q.w).T


def _box_outline(marker, cm) -> np.ndarray:
    """The 8 corners of a CUBE marker (enlarged by BOX_ENLARGE about its centre) in edt_cm."""
    p, q, s = marker.pose.position, marker.pose.orientation, marker.scale
    signs = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])
    corners = signs * np.array([s.x, s.y, s.z]) * BOX_ENLARGE @ _quat_matrix(q.x, q.y, q.z, q.w).T
    return _in_cm(np.array([p.x, p.y, p.z]) + corners, cm)


def plot_scene(path: str | Path, out: str | Path, times: list[float] | None = None) -> Path:
    """Draw the marker scene at ``times`` (log seconds; default: four spread over the log) into ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon
    from scipy.spatial import ConvexHull

    scene = read_scene(path)
    if not scene:
        raise ValueError(f"{path}: no ~/markers with an edt_cm transform in /tf")
    stamps = np.array(sorted(scene))
    wanted = np.linspace(stamps[0], stamps[-1], 4) if times is None else np.asarray(times) * 1e9
    chosen = [int(stamps[np.argmin(np.abs(stamps - w))]) for w in wanted]
    fig, axes = plt.subplots(1, len(chosen), figsize=(3.2 * len(chosen), 5.2), sharex=True, sharey=True,
                             squeeze=False)
    reach = 50.0  # along-track half width (m) of every panel: the same stretch everywhere
    for ax, t_ns in zip(axes[0], chosen, strict=True):
        entry = scene[t_ns]
        line, *boxes = entry["markers"].markers
        pts = _in_cm(_marker_points(line), entry["cm"])
        colours = np.array([[c.r, c.g, c.b, c.a] for c in line.colors])
        xy = pts[:, [1, 0]] / [1.0, 1e3]  # along-track (m), radial (km)
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        ax.add_collection(LineCollection(segments, colors=colours[:-1], linewidths=3))
        for box in boxes:
            corners = _box_outline(box, entry["cm"])[:, [1, 0]] / [1.0, 1e3]
            hull = corners[ConvexHull(corners).vertices]
            c = box.color
            ax.add_patch(Polygon(hull, closed=True, facecolor=(c.r, c.g, c.b, 0.8), edgecolor="k", lw=0.5))
        ax.plot(0.0, 0.0, "k+", ms=8)
        reach = max(reach, 1.2 * float(np.abs(xy[:, 0]).max()))
        ax.set_title(f"t = {t_ns / 1e9:.0f} s")
        ax.set_xlabel("along-track y (m)")
        ax.grid(alpha=0.3)
    axes[0][0].set_xlim(-reach, reach)
    axes[0][0].autoscale(axis="y")
    axes[0][0].set_ylabel("radial x (km), frame edt_cm")
    sm = plt.cm.ScalarMappable(cmap=matplotlib.colors.LinearSegmentedColormap.from_list(
        "edt", [(0, 0.2, 1), (1, 0.2, 0)]), norm=matplotlib.colors.Normalize(0, 1))
    fig.colorbar(sm, ax=axes[0].tolist(), label="tension / sim.marker_tension_max (grey: slack)", shrink=0.8)
    fig.suptitle(f"~/markers from {Path(path).name} in frame edt_cm (+: centre of mass; "
                 f"boxes {BOX_ENLARGE:.0f}x enlarged, along-track stretched)", fontsize=9)
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m edt_ros.analyze.scene_figure", description=__doc__.split("\n")[0])
    p.add_argument("log", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--times", type=float, nargs="+", help="log times (s) to draw")
    args = p.parse_args(argv)
    try:
        print(plot_scene(args.log, args.out, args.times))
    except (ValueError, OSError) as exc:
        print(f"scene_figure: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
