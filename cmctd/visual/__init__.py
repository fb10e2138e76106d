"""The Visual PointMaze family: 64x64 frames of the PointMaze worlds, the VAE, position estimator and inverse dynamics, knowledge from estimated positions, PNGs."""
