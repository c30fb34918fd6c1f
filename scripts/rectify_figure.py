#!/usr/bin/env python3
"""The rectification figure of ``docs/cameras.md``, and the vertical offsets it quotes.

``python scripts/rectify_figure.py`` reads the EuRoC frames in ``../shared/data/euroc_micro`` (or
``--data``), rectifies them with their own ``sensor.yaml`` files and writes
``docs/images/euroc_rectified.png``: one raw pair above the same pair rectified, with horizontal lines
across both images of a row. It prints the median vertical offset of SIFT features matched between
left and right, raw and rectified, over every ``--step``-th pair of the sequence.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

import rig

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "euroc_micro"
LINE_COLOURS = [(0, 200, 255), (60, 220, 60), (255, 120, 40), (200, 60, 255)]


def panel(left: np.ndarray, right: np.ndarray, title: str, spacing: int) -> np.ndarray:
    """Left and right side by side, in colour, with a title and lines every ``spacing`` rows."""
    gap = np.full((left.shape[0], 8), 255, np.uint8)
    image = cv2.cvtColor(np.hstack([left, gap, right]), cv2.COLOR_GRAY2BGR)
    for i, y in enumerate(range(spacing // 2, image.shape[0], spacing)):
        cv2.line(image, (0, y), (image.shape[1] - 1, y), LINE_COLOURS[i % len(LINE_COLOURS)], 1, cv2.LINE_AA)
    header = np.zeros((30, image.shape[1], 3), np.uint8)
    cv2.putText(header, title, (10, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return np.vstack([header, image])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA, help="ASL/EuRoC dataset folder (holding mav0)")
    parser.add_argument("--frame", type=int, default=47, help="index of the pair drawn")
    parser.add_argument("--step", type=int, default=5, help="measure every STEP-th pair")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images" / "euroc_rectified.png")
    args = parser.parse_args(argv)
    try:
        calib = rig.load_calibration(args.data)
        sequence = rig.read_asl(args.data)
        if not 0 <= args.frame < len(sequence):
            raise rig.RigError(f"--frame must be in 0..{len(sequence) - 1}, not {args.frame}")
        rectifier = rig.Rectifier(calib)
        left, right = sequence[args.frame].load()
        rl, rr = rectifier.rectify(left, right)
        measured = [sequence[i].load() for i in range(0, len(sequence), max(1, args.step))]
    except rig.RigError as exc:
        print(f"rectify_figure: error: {exc}", file=sys.stderr)
        return 2
    raw = rig.vertical_offset(measured)
    after = rig.vertical_offset([rectifier.rectify(a, b) for a, b in measured])
    name = sequence[args.frame].name
    raw_title = f"raw cam0 | cam1, frame {name}: median vertical offset {raw.median_px:.1f} px"
    figure = np.vstack([
        panel(left, right, raw_title, 48),
        np.full((10, 2 * left.shape[1] + 8, 3), 255, np.uint8),
        panel(rl, rr, f"rectified: median vertical offset {after.median_px:.2f} px", 48),
    ])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), figure, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(f"{sequence.summary()}; measured on {len(measured)} pairs")
    print(f"rectified: focal {rectifier.focal_px:.2f} px, baseline {rectifier.baseline_m * 100:.2f} cm")
    for label, offset in (("raw", raw), ("rectified", after)):
        print(f"{label:9s} median |dy| {offset.median_px:.3f} px, 90th percentile {offset.p90_px:.3f} px, "
              f"{offset.matches} matches")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
