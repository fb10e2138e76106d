"""The execution seam: composer logic written once, run in-process or on Ray actors."""
