"""Random video augmentations for the multiview batch of SupCon (paper III-D, eq. 2) and backbone pretraining.

Each view of a clip x (T, 3, S, S) in [0, 1] gets, in order:
- a temporal crop: a contiguous window covering a fraction in ``temporal_scale`` of the clip, resampled to T
  frames (the state change may sit anywhere in a longer clip);
- a spatial crop: a square-ish box covering a fraction in ``spatial_scale`` of the area (aspect ratio in
  ``aspect``), resized back to S x S;
- a colour jitter: brightness, contrast, saturation and per-channel gain, the same for every frame, and with
  probability ``grayscale_prob`` a conversion to gray (colour is a property of the scene, not of the task);
- with probability ``zoom_out_prob``, a zoom-out: the clip shrunk by a factor in [``zoom_out_min``, 1] and
  placed at a random position on a canvas of its mean colour, so the action fills only part of the frame,
  as it does in a wide robot camera (DESIGN.md's "match the robot's scale" lever; off by default).
There is deliberately no horizontal flip: left/right classes exist ("from left to right", turning a faucet
to the right), and a mirrored clip would carry the wrong label. All randomness comes from the generator.
"""

from __future__ import annotations

import dataclasses

import torch
import torch.nn.functional as F


@dataclasses.dataclass
class VideoAugmentation:
    temporal_scale: tuple[float, float] = (0.7, 1.0)
    spatial_scale: tuple[float, float] = (0.6, 1.0)
    aspect: tuple[float, float] = (0.8, 1.25)
    brightness: float = 0.25  # factor in [1 - b, 1 + b]
    contrast: float = 0.25
    saturation: float = 0.3
    channel_gain: float = 0.1  # per-channel factor in [1 - g, 1 + g] (white balance)
    grayscale_prob: float = 0.0
    zoom_out_prob: float = 0.0
    zoom_out_min: float = 0.5  # smallest linear scale of a zoomed-out clip

    def __call__(self, clips: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """(B, T, 3, S, S) in [0, 1] -> one random view of each clip, same shape."""
        return torch.stack([self.augment_one(c, generator) for c in clips])

    def augment_one(self, clip: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """(T, 3, S, S) in [0, 1] -> (T, 3, S, S)."""
        t, _, h, w = clip.shape

        def uniform(lo: float, hi: float, n: int = 1) -> torch.Tensor:
            return lo + (hi - lo) * torch.rand(n, generator=generator)

        # temporal crop, resampled to t frames (nearest)
        length = max(2, round(t * float(uniform(*self.temporal_scale))))
        start = int(torch.randint(0, t - length + 1, (1,), generator=generator)) if length < t else 0
        idx = torch.round(torch.linspace(start, start + length - 1, t)).long()
        clip = clip[idx]
        # spatial crop
        area = float(uniform(*self.spatial_scale))
        ratio = float(uniform(*self.aspect))
        ch = min(h, max(2, round(h * (area / ratio) ** 0.5)))
        cw = min(w, max(2, round(w * (area * ratio) ** 0.5)))
        y0 = int(torch.randint(0, h - ch + 1, (1,), generator=generator))
        x0 = int(torch.randint(0, w - cw + 1, (1,), generator=generator))
        clip = clip[:, :, y0 : y0 + ch, x0 : x0 + cw]
        if (ch, cw) != (h, w):
            clip = F.interpolate(clip, size=(h, w), mode="bilinear", align_corners=False)
        # colour jitter, shared by all frames of the view
        gray = clip.mean(1, keepdim=True)  # (T, 1, S, S)
        clip = gray + (clip - gray) * float(uniform(1 - self.saturation, 1 + self.saturation))
        mean = clip.mean()
        clip = mean + (clip - mean) * float(uniform(1 - self.contrast, 1 + self.contrast))
        clip = clip * float(uniform(1 - self.brightness, 1 + self.brightness))
        gain = uniform(1 - self.channel_gain, 1 + self.channel_gain, 3).view(1, 3, 1, 1)
        clip = (clip * gain).clamp(0.0, 1.0)
        if self.grayscale_prob > 0 and float(uniform(0, 1)) < self.grayscale_prob:
            clip = clip.mean(1, keepdim=True).expand_as(clip).contiguous()
        if self.zoom_out_prob > 0 and float(uniform(0, 1)) < self.zoom_out_prob:
            clip = self._zoom_out(clip, float(uniform(self.zoom_out_min, 1.0)), generator)
        return clip

    @staticmethod
    def _zoom_out(clip: torch.Tensor, scale: float, generator: torch.Generator | None) -> torch.Tensor:
        """(T, 3, S, S) -> the clip shrunk by ``scale`` on a canvas of its mean colour, same shape."""
        t, _, h, w = clip.shape
        sh, sw = max(2, round(h * scale)), max(2, round(w * scale))
        small = F.interpolate(clip, size=(sh, sw), mode="bilinear", align_corners=False, antialias=True)
        canvas = clip.mean(dim=(0, 2, 3), keepdim=True).expand(t, 3, h, w).clone()
        y0 = int(torch.randint(0, h - sh + 1, (1,), generator=generator))
        x0 = int(torch.randint(0, w - sw + 1, (1,), generator=generator))
        canvas[:, :, y0 : y0 + sh, x0 : x0 + sw] = small
        return canvas
