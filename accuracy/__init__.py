"""Accuracy evaluation of the matcher: reading stereo pairs and ground truth, the OpenCV anchors,
the metrics, pictures of disparity maps, and one pair through the golden model with its report.

Floating point and OpenCV; the bit-exact specification of the hardware is :mod:`golden`.
"""
