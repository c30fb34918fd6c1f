"""The obstacle-warning application on top of the matcher: camera model, obstacle detection, tracking
over frames, the warning policy, generated scenes and their evaluation.

Floating point and OpenCV; the bit-exact specification of the hardware is :mod:`golden`.
"""
