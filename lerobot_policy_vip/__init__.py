"""Entry module for LeRobot's plugin discovery.

LeRobot imports every installed distribution whose name starts with ``lerobot_policy_`` by that exact
name (``lerobot.utils.import_utils.register_third_party_plugins``). Importing ``lerobot_vip`` registers
the ``vip`` policy type, the ``vip_tabletop`` env type and the ViP processor steps.
"""

import lerobot_vip  # noqa: F401
