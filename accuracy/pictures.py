"""Pictures a person can open: colour-mapped disparity maps and labelled side-by-side strips."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["colorize", "grey_panel", "strip", "write_png"]


def colorize(disparity: np.ndarray, vmax: float, vmin: float = 0.0) -> np.ndarray:
    """BGR picture of a disparity map (turbo colour map, near is red); unknown pixels are black."""
    d = np.asarray(disparity, dtype=np.float32)
    known = np.isfinite(d)
    scaled = np.zeros(d.shape, dtype=np.uint8)
    scaled[known] = np.clip((d[known] - vmin) * 255.0 / max(vmax - vmin, 1e-6), 0, 255).astype(np.uint8)
    out = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)
    out[~known] = 0
    return out


def grey_panel(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.asarray(img, dtype=np.uint8), cv2.COLOR_GRAY2BGR)


def strip(panels, titles, columns: int | None = None) -> np.ndarray:
    """Panels (BGR, one size) side by side in rows of ``columns``, each with its title above."""
    h, w = panels[0].shape[:2]
    columns = columns or len(panels)
    bar = 28
    tiles = []
    for img, title in zip(panels, titles):
        tile = np.full((h + bar, w, 3), 255, dtype=np.uint8)
        tile[bar:] = img
        cv2.putText(tile, title, (6, bar - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(tile)
    while len(tiles) % columns:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.hstack(tiles[k:k + columns]) for k in range(0, len(tiles), columns)]
    return np.vstack(rows)


def write_png(path: str, img: np.ndarray, scale: float = 1.0) -> None:
    """Write a PNG (maximum compression), optionally scaled down for documentation."""
    if scale != 1.0:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    if not cv2.imwrite(path, img, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise OSError(f"cannot write {path}")
