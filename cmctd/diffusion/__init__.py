"""The diffusion planner: network, model and checkpoint file, noise schedule, guidance, sampling requests, the batched sampler and model server, training."""
