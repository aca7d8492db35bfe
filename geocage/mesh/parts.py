"""Convex parts on disk: the artefact decompose writes and synthesize, verify and certify read.

One ``parts.npz`` (no pickle): the parts' vertices and faces concatenated, with the
offset of each part's first vertex and face.
"""

from __future__ import annotations

import numpy as np

__all__ = ["save_parts", "load_parts"]


def save_parts(path, parts: list[tuple[np.ndarray, np.ndarray]]) -> None:
    """Convex parts as one npz (no pickle): concatenated vertices and faces with offsets."""
    vertex_offsets = np.cumsum([0] + [len(v) for v, _ in parts])
    face_offsets = np.cumsum([0] + [len(f) for _, f in parts])
    with open(path, "wb") as handle:
        np.savez(handle, vertices=np.concatenate([v for v, _ in parts]),
                 faces=np.concatenate([f for _, f in parts]),
                 vertex_offsets=vertex_offsets, face_offsets=face_offsets)


def load_parts(path) -> list[tuple[np.ndarray, np.ndarray]]:
    """Inverse of :func:`save_parts`."""
    with np.load(path, allow_pickle=False) as data:
        vertices, faces = data["vertices"], data["faces"]
        vo, fo = data["vertex_offsets"], data["face_offsets"]
        return [(vertices[vo[i]:vo[i + 1]].astype(np.float64), faces[fo[i]:fo[i + 1]].astype(np.int64))
                for i in range(len(vo) - 1)]
