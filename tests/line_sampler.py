"""A fixed tiny 'model' for search tests: straight plans at top speed toward the target, with a random
turn that a larger guidance scale narrows. Deterministic in each call's seed; picklable, so Ray tests
serve it from the model-server actor like a real model."""

import numpy as np


class LineSampler:
    horizon = 20
    frame_stack = 5

    def __init__(self, delay: float = 0.0):
        self.histories = []
        self.delay = delay      # seconds per call: lets Ray tests catch a search in flight

    def sample_many(self, calls):
        if self.delay:
            import time
            time.sleep(self.delay)
        return [self._one(c.request, c.seed) for c in calls]

    def _one(self, request, seed):
        rng = np.random.default_rng(seed)
        self.histories.append(request.history)
        d = request.targets - request.starts
        angle = np.arctan2(d[:, 1], d[:, 0]) + rng.normal(0.0, 2.0, len(request)) / (1.0 + request.scales)
        step = 0.2 * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        return request.starts[:, None] + np.arange(self.horizon + 1)[None, :, None] * step[:, None]
