"""cmctd: Compositional Monte Carlo Tree Diffusion, the algorithm and the worlds (no Ray here)."""

__version__ = "0.1.0"
