"""Reading and writing prompt videos and clips as uint8 (T, H, W, 3) arrays.

Accepted on read: video files pyav can decode (.mp4, .webm, .avi, .mov, .mkv, .gif), ``.npy``
arrays of frames, and directories of ``.png``/``.jpg`` frames (sorted by name). Every failure raises
:class:`PromptVideoError` naming the file and the fix.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

VIDEO_SUFFIXES = {".mp4", ".webm", ".avi", ".mov", ".mkv", ".gif"}
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg"}


class PromptVideoError(ValueError):
    """A prompt video file is missing, unreadable, empty or malformed."""


def read_video(path: str | Path) -> np.ndarray:
    """Decode a video (file, .npy or frame directory) to uint8 frames of shape (T, H, W, 3)."""
    path = Path(path).expanduser()
    if not path.exists():
        raise PromptVideoError(
            f"Prompt video '{path}' does not exist; check the path (relative paths in a prompt set "
            "are resolved against the prompt-set file's folder)."
        )
    try:
        if path.is_dir():
            frames = _read_frame_dir(path)
        elif path.suffix.lower() == ".npy":
            frames = np.load(path, allow_pickle=False)
        elif path.suffix.lower() in VIDEO_SUFFIXES:
            frames = _read_with_pyav(path)
        else:
            raise PromptVideoError(
                f"Prompt video '{path}' has an unsupported extension '{path.suffix}'; use one of "
                f"{sorted(VIDEO_SUFFIXES | {'.npy'})} or a directory of PNG/JPG frames."
            )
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
    return frames


def _read_with_pyav(path: Path) -> np.ndarray:
    import av

    with av.open(str(path)) as container:
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
    return np.stack(frames) if frames else np.zeros((0,), dtype=np.uint8)


def _read_frame_dir(path: Path) -> np.ndarray:
    from PIL import Image

    files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise PromptVideoError(f"Prompt video directory '{path}' holds no PNG/JPG frames.")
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
