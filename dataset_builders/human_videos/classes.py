"""The generated classes: SSv2 template names, the objects each acts on, and the action it simulates.

Names and ids are SSv2's (``labels.json``); the robot-task mapping lives with the reader
(:data:`lerobot_vip.human_video_dataset.ROBOT_TASK_CLASSES`). Besides the three classes that match the
robot tasks and their opposites, the set holds lifting, poking, and "pretending" twins whose hand
motion resembles a real action while nothing changes: negatives that force an encoder to look at the
object's state rather than at the hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot_vip.human_video_dataset import SSV2_CLASS_IDS


@dataclass(frozen=True)
class ClassSpec:
    """One class: its SSv2 name, target families (with weights), simulated action and its parameters.

    Actions: ``articulate`` (move a hinged or sliding part to ``goal`` "open"/"closed"), ``push``
    (move a free object, or turn a tap, in camera ``direction`` "away"/"towards"/"right"/"left"),
    ``lift`` and ``poke`` (``depth`` range in metres past the surface; negative stops short).
    """

    name: str
    families: dict[str, float]
    action: str
    params: dict = field(default_factory=dict)

    @property
    def ssv2_id(self) -> int:
        return SSV2_CLASS_IDS[self.name]


_ARTICULATED = {"drawer": 0.45, "lidbox": 0.3, "door": 0.25}

CLASS_SPECS: dict[str, ClassSpec] = {
    s.name: s
    for s in (
        ClassSpec("Closing something", _ARTICULATED, "articulate", {"goal": "closed", "pretend": False}),
        ClassSpec("Opening something", _ARTICULATED, "articulate", {"goal": "open", "pretend": False}),
        ClassSpec(
            "Pretending to close something without actually closing it",
            _ARTICULATED,
            "articulate",
            {"goal": "closed", "pretend": True},
        ),
        ClassSpec(
            "Pretending to open something without actually opening it",
            _ARTICULATED,
            "articulate",
            {"goal": "open", "pretend": True},
        ),
        ClassSpec("Moving something away from the camera", {"movable": 1.0}, "push", {"direction": "away"}),
        ClassSpec("Moving something towards the camera", {"movable": 1.0}, "push", {"direction": "towards"}),
        ClassSpec(
            "Pushing something from left to right",
            {"movable": 0.6, "tap": 0.4},
            "push",
            {"direction": "right"},
        ),
        ClassSpec(
            "Pushing something from right to left",
            {"movable": 0.6, "tap": 0.4},
            "push",
            {"direction": "left"},
        ),
        ClassSpec(
            "Lifting something up completely without letting it drop down",
            {"movable": 1.0},
            "lift",
            {"pretend": False},
        ),
        ClassSpec("Pretending to pick something up", {"movable": 1.0}, "lift", {"pretend": True}),
        ClassSpec(
            "Poking something so it slightly moves", {"movable": 1.0}, "poke", {"depth": (0.012, 0.03)}
        ),
        ClassSpec(
            "Poking something so lightly that it doesn't or almost doesn't move",
            {"movable": 1.0},
            "poke",
            {"depth": (0.0, 0.0015)},
        ),
        ClassSpec("Pretending to poke something", {"movable": 1.0}, "poke", {"depth": (-0.045, -0.015)}),
    )
}
CLASS_NAMES: tuple[str, ...] = tuple(sorted(CLASS_SPECS, key=lambda n: SSV2_CLASS_IDS[n]))
