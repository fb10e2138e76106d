"""The frame autoencoder of the visual worlds: a convolutional VAE, 64×64×3 frames <-> 8 latent numbers.

As the paper (appendix C, visual maze, after MCTD): frames are encoded into an 8-dimensional latent in
which plans are made. The maze's frames are one static picture but for a ~2-pixel agent, so a plain
pixel loss is met by drawing the background and blurring the agent away; the reconstruction loss
therefore weights the pixels that differ from the dataset's median frame (`foreground`, learned from
the frames alone) `FOREGROUND_WEIGHT` times more.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

#: How much more a pixel that differs from the median frame counts in the reconstruction loss.
FOREGROUND_WEIGHT = 200.0
#: A pixel differs from the median frame when a channel is this far off (of 1).
FOREGROUND_THRESHOLD = 0.1
#: The encoders `VAEConfig.encoder` names.
ENCODERS = ("keypoints", "difference", "conv")


@dataclass(frozen=True)
class VAEConfig:
    latent: int = 8
    width: int = 16
    beta: float = 1.0
    #: 'keypoints': the latent means are the expected image coordinates of latent / 2 learned feature
    #: maps (a spatial soft-argmax, as deep spatial autoencoders); 'difference': the same keypoints over the
    #: frame and its difference from the median frame (the large maze's ~2×2-pixel agent is then the one
    #: bright spot; over the frame alone its keypoints missed it by > 2.9 units in 10 % of frames);
    #: 'conv': strided convolutions to 4×4 and a linear layer (it held the large maze's agent to a median
    #: 2.5 units only)
    encoder: str = "keypoints"

    def to_dict(self) -> dict:
        return asdict(self)


class VAE(nn.Module):
    """Encoder (`VAEConfig.encoder`) to the latent's mean and log-variance; the decoder lifts the latent
    linearly to 4×4 and upsamples with four stride-2 transposed convolutions. Frames are float
    [B, 3, 64, 64] in [0, 1]."""

    def __init__(self, config: VAEConfig, background: torch.Tensor | None = None):
        super().__init__()
        if config.encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {config.encoder!r} (one of {', '.join(ENCODERS)})")
        self.config = config
        w = config.width
        chans = [3, w, 2 * w, 4 * w, 4 * w]
        if self.keypoints:
            if config.latent % 2:
                raise ValueError("a keypoint latent has an x and a y per keypoint (an even size)")
            inputs = 3
            if config.encoder == "difference":
                # the median frame the encoder subtracts: part of the model (saved with it)
                self.register_buffer("background", torch.zeros(3, 64, 64) if background is None else background.clone())
                inputs = 6
            self.encoder = nn.Sequential(nn.Conv2d(inputs, w, 5, 1, 2), nn.GELU(), nn.Conv2d(w, w, 3, 1, 1), nn.GELU(),
                                         nn.Conv2d(w, config.latent // 2, 1))
            self.temperature = nn.Parameter(torch.zeros(()))
            self.logvar = nn.Parameter(torch.full((config.latent,), -6.0))
        else:
            enc: list[nn.Module] = []
            for a, b in zip(chans[:-1], chans[1:]):
                enc += [nn.Conv2d(a, b, 4, 2, 1), nn.GELU()]
            self.encoder = nn.Sequential(*enc, nn.Flatten(), nn.Linear(chans[-1] * 16, 2 * config.latent))
        dec: list[nn.Module] = []
        rev = chans[::-1]
        for a, b in zip(rev[:-1], rev[1:]):
            dec += [nn.ConvTranspose2d(a, b, 4, 2, 1), nn.GELU()]
        self.lift = nn.Linear(config.latent, chans[-1] * 16)
        self.decoder = nn.Sequential(*dec[:-1])
        self._top = chans[-1]

    @property
    def keypoints(self) -> bool:
        """Whether the latent means are keypoint coordinates (the 'keypoints' and 'difference' encoders)."""
        return self.config.encoder in ("keypoints", "difference")

    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, log-variance) [B, latent] of frames [B, 3, 64, 64]."""
        if self.keypoints:
            if self.config.encoder == "difference":
                frames = torch.cat([frames, frames - self.background], dim=1)
            maps = self.encoder(frames)                                   # [B, K, H, W]
            b, k, h, w = maps.shape
            attn = torch.softmax(maps.flatten(2) * self.temperature.exp() * 10.0, dim=-1).view(b, k, h, w)
            ys = torch.linspace(-1.0, 1.0, h, device=frames.device)
            xs = torch.linspace(-1.0, 1.0, w, device=frames.device)
            mean = torch.cat([(attn.sum(2) * xs).sum(-1), (attn.sum(3) * ys).sum(-1)], dim=-1)   # [B, 2K]
            return mean, self.logvar.clamp(-10.0, 5.0).expand_as(mean)
        mean, logvar = self.encoder(frames).chunk(2, dim=-1)
        return mean, logvar.clamp(-10.0, 5.0)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """Frames [B, 3, 64, 64] in [0, 1] of latents [B, latent]."""
        return torch.sigmoid(self.decoder(self.lift(z).view(-1, self._top, 4, 4)))

    def loss(self, frames: torch.Tensor, background: torch.Tensor,
             generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """The weighted reconstruction error plus beta times the KL term, per frame, and the latent means."""
        mean, logvar = self.encode(frames)
        eps = torch.randn(mean.shape, generator=generator)
        recon = self.decode(mean + eps * (0.5 * logvar).exp())
        weight = 1.0 + FOREGROUND_WEIGHT * foreground(frames, background)
        rec = (weight * (recon - frames) ** 2).sum(dim=(1, 2, 3))
        kl = 0.5 * (mean ** 2 + logvar.exp() - 1.0 - logvar).sum(dim=-1)
        return (rec + self.config.beta * kl).mean(), mean


def foreground(frames: torch.Tensor, background: torch.Tensor) -> torch.Tensor:
    """[B, 1, H, W]: 1 where a frame differs from the median frame `background` [3, H, W]."""
    return ((frames - background).abs().amax(dim=1, keepdim=True) > FOREGROUND_THRESHOLD).float()


def to_tensor(frames) -> torch.Tensor:
    """uint8 frames [B, H, W, 3] -> float [B, 3, H, W] in [0, 1]."""
    return torch.as_tensor(frames).permute(0, 3, 1, 2).float().div_(255.0)
