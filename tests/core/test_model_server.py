"""The model server: a merged batch of sampling calls gives each call what it gives alone."""

import numpy as np

from cmctd.diffusion.request import candidates_request
from cmctd.diffusion.sampler import SampleCall


def test_model_server_merged_batch_matches_separate_calls(tiny_model):
    from cmctd.diffusion.model_server import ModelServer

    server = ModelServer(tiny_model)
    reqs = [candidates_request([[0.0, 0.0]], (8.0, 0.0), (0.0, 1.0), 3),
            candidates_request(np.array([[1.0, 0.0], [1.2, 0.1]]), (0.0, 8.0), (2.0,), 2, "position")]
    calls = [SampleCall(reqs[0], 1, 4), SampleCall(reqs[1], 2, 4), SampleCall(reqs[0], 3, 4, jump=2)]
    merged = server.sample_many(calls)
    assert server.stats.batches == 2                      # two schedules: (4, 1) merged, (4, 2) alone
    alone = [ModelServer(tiny_model).sample_many([c])[0] for c in calls]
    for m, a in zip(merged, alone):
        assert m.shape == a.shape and np.allclose(m, a, atol=1e-5)
