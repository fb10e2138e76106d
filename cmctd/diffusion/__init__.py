"""The learned planner of every family: a Diffusion Forcing denoiser of plans, and how it is trained, stored,
guided, sampled and served. The search reaches it only through the torch-free `sampler` and `request`, so trees
(and Ray tree actors) never hold a model.

- `network` — the denoising transformer over frame-stacked state tokens, one noise level per token.
- `model` — a trained planner model: network + normalisation + world id; its checkpoint saved and loaded.
- `checkpoint_file` — every trained network's file: tensors and JSON, weights-only load, atomic, content-hashed.
- `schedule` — the noise schedule and DDIM / jumpy stepping; arrays, never weights.
- `guidance` — goal and position guidance, the guidance sets, the hold projection (objects moved by a gripper).
- `request` — what a search asks for: `SampleRequest` rows and the `Hold` rule, built without torch.
- `sampling` — the one batched guided `sample` / `denoise`, joining model, schedule and guidance.
- `sampler` — the denoiser as the search sees it: the `Sampler` protocol, `SampleCall`, the batching rule.
- `model_server` — the in-process denoiser: the calls of many trees merged into shared forward passes.
- `training` — training on a dataset's windows: Diffusion Forcing noise levels, x0 loss, EMA weights.
"""
