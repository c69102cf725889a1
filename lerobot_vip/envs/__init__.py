"""Simulation environments of lerobot-vip; importing this registers the LeRobot env type ``vip_tabletop``."""

from lerobot_vip.envs.configuration_tabletop import TableTopEnvConfig

__all__ = ["TableTopEnvConfig"]
