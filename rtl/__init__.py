"""Amaranth RTL of the spline-GA stereo engine. Every block reads its parameters from
:class:`golden.config.Config`."""
