"""The PointMaze family: OGBench's medium / large / giant mazes, stitch data, the data / paper / map knowledge, the waypoint tracker, the scripted oracle, PNGs."""
