"""Host side of the project: elaboration and simulation drivers, the co-simulation and the toolflow (the
command line is :mod:`cli`)."""
