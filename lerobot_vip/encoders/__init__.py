"""Video encoders f_theta (paper III-C, III-D). Importing this package registers every built-in type."""

from lerobot_vip.encoders.backbone import (
    VideoBackbone,
    VideoBackboneConfig,
    available_backbone_types,
    make_backbone,
    register_backbone,
)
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
from lerobot_vip.encoders.conv3d import Conv3dBackbone, Conv3dBackboneConfig
from lerobot_vip.encoders.pixel_stats import PixelStatsEncoder, PixelStatsEncoderConfig
from lerobot_vip.encoders.projection import ProjectionHead
from lerobot_vip.encoders.videomae import DEFAULT_VIDEOMAE_ID, VideoMAEBackbone, VideoMAEBackboneConfig
from lerobot_vip.encoders.vip_encoder import ViPEncoderConfig, ViPVideoEncoder

__all__ = [
    "DEFAULT_VIDEOMAE_ID",
    "Conv3dBackbone",
    "Conv3dBackboneConfig",
    "ProjectionHead",
    "VideoBackbone",
    "VideoBackboneConfig",
    "VideoMAEBackbone",
    "VideoMAEBackboneConfig",
    "ViPEncoderConfig",
    "ViPVideoEncoder",
    "available_backbone_types",
    "make_backbone",
    "register_backbone",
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
