"""Video encoders f_theta (paper III-C, III-D). Importing this package registers every built-in type."""

from lerobot_vip.encoders.base import (
    VideoEncoder,
    VideoEncoderConfig,
    VideoInputError,
    available_encoder_types,
    load_video_encoder,
    register_encoder,
    sample_frame_indices,
    validate_frames,
)
from lerobot_vip.encoders.pixel_stats import PixelStatsEncoder, PixelStatsEncoderConfig

__all__ = [
    "PixelStatsEncoder",
    "PixelStatsEncoderConfig",
    "VideoEncoder",
    "VideoEncoderConfig",
    "VideoInputError",
    "available_encoder_types",
    "load_video_encoder",
    "register_encoder",
    "sample_frame_indices",
    "validate_frames",
]
