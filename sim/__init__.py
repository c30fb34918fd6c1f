"""Host side of the project: the command line, the simulation drivers and the toolflow scripts."""
