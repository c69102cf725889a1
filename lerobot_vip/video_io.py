"""Reading and writing prompt videos and clips as uint8 (T, H, W, 3) arrays.

Accepted on read: video files pyav can decode (.mp4, .webm, .avi, .mov, .mkv, .gif), ``.npy``
arrays of frames, and directories of ``.png``/``.jpg`` frames (sorted by name). Every failure raises
:class:`PromptVideoError` naming the file and the fix.

Prompt videos come from phones (1920x1080 or 4K, 30-60 fps, tens of seconds) while an encoder looks at
T = 16 frames of S = 64-224 pixels. ``read_video(path, num_frames=T, max_side=M)`` therefore streams: it
decodes every frame (H.264 cannot skip to arbitrary frames: x264 puts one keyframe in 250) but converts to
RGB only the T frames the encoder samples, resized as they come (libswscale) so that no side exceeds M,
and keeps nothing else: memory no longer grows with the clip's length or resolution.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

VIDEO_SUFFIXES = {".mp4", ".webm", ".avi", ".mov", ".mkv", ".gif"}
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg"}


class PromptVideoError(ValueError):
    """A prompt video file is missing, unreadable, empty or malformed."""


@dataclass(frozen=True)
class VideoInfo:
    """What a prompt video holds, read without decoding its frames."""

    num_frames: int
    fps: float | None  # None for .npy arrays and frame directories
    height: int
    width: int

    @property
    def duration_s(self) -> float | None:
        return None if not self.fps else self.num_frames / self.fps


def read_video(path: str | Path, num_frames: int | None = None, max_side: int | None = None) -> np.ndarray:
    """Decode a video (file, .npy or frame directory) to uint8 frames of shape (T, H, W, 3).

    Args:
        num_frames: keep only the ``num_frames`` frames an encoder samples from the whole clip
            (``encoders.base.sample_frame_indices``: uniform, first and last included), decoding but never
            storing the others; None keeps every frame.
        max_side: frames larger than this on either side are downscaled as they are decoded, keeping their
            aspect ratio (the encoder resizes them to S x S anyway); None keeps the decoded size.
    """
    path = _existing(path)
    try:
        if path.is_dir():
            frames = _read_frame_dir(path, num_frames)
        elif path.suffix.lower() == ".npy":
            frames = np.load(path, allow_pickle=False, mmap_mode="r")
            if num_frames is not None and frames.ndim >= 1 and len(frames):
                frames = frames[_picks(len(frames), num_frames)]
            frames = np.asarray(frames)
        elif path.suffix.lower() in VIDEO_SUFFIXES:
            frames = _read_with_pyav(path, num_frames, max_side)
        else:
            raise _unsupported(path)
    except PromptVideoError:
        raise
    except Exception as err:  # noqa: BLE001 - decoder errors vary by backend; re-raised with the file named
        raise PromptVideoError(
            f"Prompt video '{path}' could not be read ({type(err).__name__}: {err}); "
            "re-encode it (e.g. ffmpeg -i in.ext -c:v libx264 out.mp4)."
        ) from err
    if not isinstance(frames, np.ndarray) or frames.size == 0 or len(frames) == 0:
        raise PromptVideoError(f"Prompt video '{path}' holds no frames; record or export it again.")
    if frames.ndim == 3:
        raise PromptVideoError(f"Prompt video '{path}' has grayscale frames {frames.shape}; save it as RGB.")
    if frames.ndim != 4 or frames.shape[-1] not in (3, 4):
        raise PromptVideoError(
            f"Prompt video '{path}' has frames of shape {frames.shape}; expected (T, H, W, 3)."
        )
    if frames.shape[-1] == 4:
        raise PromptVideoError(f"Prompt video '{path}' has 4 channels (RGBA); save it as RGB (drop alpha).")
    if frames.dtype != np.uint8:
        raise PromptVideoError(
            f"Prompt video '{path}' has dtype {frames.dtype}; expected uint8 frames in [0, 255]."
        )
    if max_side is not None and max(frames.shape[1:3]) > max_side and not _is_video_file(path):
        frames = _downscale_array(frames, max_side)
    return frames


def probe_video(path: str | Path) -> VideoInfo:
    """Frame count, frame rate and size of a prompt video, from its header (video files), its array header
    (.npy) or its file list and first frame (frame directories); no frame is decoded."""
    path = _existing(path)
    try:
        if path.is_dir():
            files = _frame_files(path)
            from PIL import Image

            width, height = Image.open(files[0]).size
            return VideoInfo(len(files), None, height, width)
        if path.suffix.lower() == ".npy":
            shape = tuple(np.load(path, allow_pickle=False, mmap_mode="r").shape) + (
                0,
                0,
                0,
            )  # read_video checks it
            return VideoInfo(shape[0], None, shape[1], shape[2])
        if not _is_video_file(path):
            raise _unsupported(path)
        import av

        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            fps = float(stream.average_rate) if stream.average_rate else None
            return VideoInfo(_count_frames(container, stream), fps, stream.height, stream.width)
    except PromptVideoError:
        raise
    except Exception as err:  # noqa: BLE001
        raise PromptVideoError(
            f"Prompt video '{path}' could not be read ({type(err).__name__}: {err}); "
            "re-encode it (e.g. ffmpeg -i in.ext -c:v libx264 out.mp4)."
        ) from err


def _existing(path: str | Path) -> Path:
    path = Path(path).expanduser()
    if not path.exists():
        raise PromptVideoError(
            f"Prompt video '{path}' does not exist; check the path (relative paths in a prompt set "
            "are resolved against the prompt-set file's folder)."
        )
    return path


def _is_video_file(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES


def _unsupported(path: Path) -> PromptVideoError:
    return PromptVideoError(
        f"Prompt video '{path}' has an unsupported extension '{path.suffix}'; use one of "
        f"{sorted(VIDEO_SUFFIXES | {'.npy'})} or a directory of PNG/JPG frames."
    )


def _picks(num_available: int, num_frames: int) -> np.ndarray:
    from lerobot_vip.encoders.base import sample_frame_indices

    return sample_frame_indices(num_available, num_frames)


def _scaled_size(height: int, width: int, max_side: int | None) -> tuple[int, int]:
    """(height, width) with neither side above ``max_side``, aspect kept (even sizes for the scaler)."""
    if max_side is None or max(height, width) <= max_side:
        return height, width
    scale = max_side / max(height, width)
    return max(2, round(height * scale)), max(2, round(width * scale))


def _downscale_array(frames: np.ndarray, max_side: int) -> np.ndarray:
    import torch
    import torch.nn.functional as F

    height, width = _scaled_size(*frames.shape[1:3], max_side)
    clip = torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float()  # (T, 3, H, W)
    clip = F.interpolate(clip, size=(height, width), mode="bilinear", align_corners=False, antialias=True)
    return clip.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy()


def _count_frames(container, stream) -> int:
    """Frames in the stream: the container's count when it has one (MP4, MOV), else its packets counted
    (WebM, MKV, GIF do not store it); demuxing reads packets without decoding them."""
    if stream.frames:
        return int(stream.frames)
    count = sum(1 for packet in container.demux(stream) if packet.size)
    container.seek(0)
    return count


def _read_with_pyav(path: Path, num_frames: int | None, max_side: int | None) -> np.ndarray:
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"  # frame- and slice-threaded decoding on every core
        height, width = _scaled_size(stream.height, stream.width, max_side)
        if (height, width) != (stream.height, stream.width):
            # The frames are shrunk several times right after decoding, so the in-loop deblocking filter is
            # skipped (about -25% decoding time at 1080p, measured); frames kept at full size are exact.
            stream.codec_context.options = {"skip_loop_filter": "all"}
        wanted = None
        if num_frames is not None:
            picks = _picks(_count_frames(container, stream), num_frames)  # (num_frames,), sorted, may repeat
            wanted = {int(i) for i in picks}
        kept: dict[int, np.ndarray] = {}
        for index, frame in enumerate(container.decode(stream)):
            if wanted is None or index in wanted:
                kept[index] = frame.reformat(width=width, height=height, format="rgb24").to_ndarray()
            if wanted is not None and index >= max(wanted):
                break
    if not kept:
        return np.zeros((0,), dtype=np.uint8)
    if wanted is None:
        return np.stack([kept[i] for i in sorted(kept)])
    # A header that over-counts frames (rare, variable-frame-rate files) leaves late picks undecoded: they
    # take the last frame decoded, which the uniform sampling would have picked as the clip's end anyway.
    return np.stack([kept[int(i)] if int(i) in kept else kept[max(kept)] for i in picks])


def _frame_files(path: Path) -> list[Path]:
    files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise PromptVideoError(f"Prompt video directory '{path}' holds no PNG/JPG frames.")
    return files


def _read_frame_dir(path: Path, num_frames: int | None = None) -> np.ndarray:
    from PIL import Image

    files = _frame_files(path)
    if num_frames is not None:
        files = [files[int(i)] for i in _picks(len(files), num_frames)]
    return np.stack([np.asarray(Image.open(f).convert("RGB")) for f in files])


def write_video(path: str | Path, frames: np.ndarray, fps: int = 10) -> Path:
    """Write uint8 (T, H, W, 3) frames as .npy (lossless) or as an H.264/VP9 video by extension."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".npy":
        np.save(path, frames)
        return path
    import av

    codec = {".webm": "libvpx-vp9", ".gif": "gif"}.get(path.suffix.lower(), "libx264")
    height, width = frames.shape[1:3]
    with av.open(str(path), mode="w") as container:
        stream = container.add_stream(codec, rate=fps)
        stream.width, stream.height = width + width % 2, height + height % 2
        stream.pix_fmt = "rgb8" if codec == "gif" else "yuv420p"
        for frame in frames:
            if width % 2 or height % 2:
                frame = np.pad(frame, ((0, height % 2), (0, width % 2), (0, 0)), mode="edge")
            for packet in stream.encode(
                av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
            ):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


def read_prompt_clip(
    path: str | Path, num_frames: int, image_size: int, min_frames: int, source: str | None = None
) -> np.ndarray:
    """The frames an encoder (T = ``num_frames``, S = ``image_size``) embeds from a prompt video, read the
    cheap way: only the T sampled frames, each at most 4 S on a side (S x S after the encoder's antialiased
    resize: 4 S keeps that resize's input well above its output). Returns uint8 (T, H', W', 3).

    A clip with fewer than ``min_frames`` frames is refused; one with fewer than T frames is accepted with a
    warning (the sampling repeats frames; a real demonstration of a task lasts a few seconds).
    """
    import warnings

    source = source or f"Prompt video '{path}'"
    info = probe_video(path)
    if info.num_frames == 0:
        raise PromptVideoError(f"{source} holds no frames; record or export it again.")
    length = f"{info.num_frames} frame(s)" + (f", {info.duration_s:.2f} s" if info.duration_s else "")
    if info.num_frames < min_frames:
        raise PromptVideoError(
            f"{source} has {length}; the encoder needs at least {min_frames} (it samples {num_frames}). Record "
            "a clip that shows the whole action, a few seconds long."
        )
    if info.num_frames < num_frames:
        warnings.warn(
            f"{source} has {length}, fewer than the {num_frames} frames the encoder samples: frames are repeated "
            "and the clip may not show a whole action. Record a few seconds of video.",
            stacklevel=2,
        )
    return read_video(path, num_frames=num_frames, max_side=4 * image_size)
