"""The cube family: OGBench's cube manipulation worlds, play data, the cube reward and knowledge, the learned controller, the plan cache, PNGs."""
