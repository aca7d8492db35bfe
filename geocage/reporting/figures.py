"""Figures in the manner of the paper's (Fig. 7: the best-scoring areas on an original and on a
noisy reconstruction), drawn with matplotlib from arrays; benchmarks/paper_figures.py reads the
store and calls these.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from geocage.reporting.tables import _pyplot


def score_panel(ax, vertices: np.ndarray, faces: np.ndarray, values: np.ndarray, balls: list[np.ndarray],
                title: str, up: str = "+z", cmap: str = "viridis") -> None:
    """One shaded mesh, faces coloured by the per-vertex ``values`` (n,) (viridis: low dark, high
    yellow), the faces of each of ``balls`` (best first) painted: the best red, the others orange."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    plt = _pyplot()
    axis = {"x": 0, "y": 1, "z": 2}[up[1]]
    v = np.roll(np.asarray(vertices, np.float64), 2 - axis, axis=1)
    if up[0] == "-":
        v[:, 1:] *= -1
    tri = v[np.asarray(faces)]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    light = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    shade = 0.45 + 0.55 * np.clip(normal @ light, 0, 1)
    face_values = np.asarray(values, np.float64)[np.asarray(faces)].mean(axis=1)
    span = np.ptp(face_values) or 1.0
    colours = plt.get_cmap(cmap)((face_values - face_values.min()) / span)[:, :3]
    for rank, ball in reversed(list(enumerate(balls))):  # the best last, so it wins where balls overlap
        inside = np.zeros(len(vertices), dtype=bool)
        inside[np.asarray(ball, dtype=np.int64)] = True
        colours[inside[np.asarray(faces)].all(axis=1)] = (0.85, 0.1, 0.1) if rank == 0 else (1.0, 0.6, 0.2)
    ax.add_collection3d(Poly3DCollection(tri, facecolors=colours * shade[:, None], edgecolor="none"))
    ax.set_xlim(-1, 1), ax.set_ylim(-1, 1), ax.set_zlim(-1, 1)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=20, azim=-60)
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)


def fig7(panels: list[dict], path: Path) -> None:
    """The paper's Fig. 7: ``panels`` are dicts with vertices, faces, values, balls, title, up;
    drawn two per row (original beside noisy)."""
    plt = _pyplot()
    rows = (len(panels) + 1) // 2
    figure = plt.figure(figsize=(8, 3.9 * rows))
    for index, panel in enumerate(panels):
        ax = figure.add_subplot(rows, 2, index + 1, projection="3d")
        score_panel(ax, panel["vertices"], panel["faces"], panel["values"], panel["balls"], panel["title"],
                    panel.get("up", "+z"))
    figure.suptitle("The five best balls (red: the best, orange: the next four);\n"
                    "elsewhere faces coloured by the score (dark: low, yellow: high)", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(figure)


def path_lines(ax, vertices: np.ndarray, path: np.ndarray, up: str = "+z", colour=(0.1, 0.3, 0.95)) -> None:
    """The edge path ``path`` (k,) vertex indices drawn over a :func:`score_panel` (same axes)."""
    axis = {"x": 0, "y": 1, "z": 2}[up[1]]
    v = np.roll(np.asarray(vertices, np.float64)[np.asarray(path, dtype=np.int64)], 2 - axis, axis=1)
    if up[0] == "-":
        v[:, 1:] *= -1
    ax.plot(v[:, 0], v[:, 1], v[:, 2], color=colour, linewidth=2.2, zorder=10)


def fig8(rows: list[dict], path: Path) -> None:
    """The paper's Fig. 8: one row per attempted grasp setting, first the noisy mesh with the
    chosen ball red (and for S1 its path blue), then one picture per manipulator marked passed
    or failed. ``rows``: dicts with vertices, faces, values, ball, path (or None), up, title and
    cells, a list of (hand name, image (h, w, 3) uint8 or None, passed bool or None)."""
    plt = _pyplot()
    columns = 1 + max(len(row["cells"]) for row in rows)
    figure = plt.figure(figsize=(3.0 * columns, 2.9 * len(rows)))
    for r, row in enumerate(rows):
        ax = figure.add_subplot(len(rows), columns, r * columns + 1, projection="3d")
        score_panel(ax, row["vertices"], row["faces"], row["values"], [row["ball"]], row["title"], row["up"])
        if row.get("path") is not None and len(row["path"]):
            path_lines(ax, row["vertices"], row["path"], row["up"])
        for c, (hand, image, passed) in enumerate(row["cells"]):
            ax = figure.add_subplot(len(rows), columns, r * columns + 2 + c)
            ax.set_axis_off()
            if image is not None:
                ax.imshow(image)
            verdict = "not run" if passed is None else ("passed" if passed else "failed")
            ax.set_title(f"{hand}: {verdict}", fontsize=9,
                         color={"passed": "darkgreen", "failed": "darkred"}.get(verdict, "black"))
    figure.suptitle("Attempted cages (as the paper's Fig. 8): noisy sample 1 with the chosen ball red (S1: its path "
                    "blue), then each hand as synthesize placed it; verdicts of the shake test", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(figure)
