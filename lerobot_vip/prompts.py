"""Prompt sources: which human video x^h prompts the robot for a given task.

A prompt set is a JSON file mapping task names to prompt videos. Paths are relative to the JSON
file. Three entry forms are accepted::

    {
      "close_drawer": "close_drawer/0.mp4",                      # one video
      "push_cup_forward": ["cup/0.mp4", "cup/1.mp4"],             # several; prompt_index picks one
      "turn_faucet_right": {"videos": ["tap/0.npy"],              # with aliases: other strings that
                            "aliases": ["turn the faucet to the right"]}  # name the task (env descriptions)
    }

``lerobot-eval`` passes the env's ``task_description`` (else its task name) as the observation's
``task``; lookups match the name or any alias, ignoring case, spaces vs underscores and trailing dots.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path


class PromptSetError(ValueError):
    """A prompt set is malformed, or has no prompt for a task."""


def _normalise(task: str) -> str:
    return " ".join(task.strip().rstrip(".").lower().replace("_", " ").split())


@dataclass
class PromptSet:
    """task name -> list of prompt video paths, with aliases."""

    videos: dict[str, list[Path]]
    aliases: dict[str, str] = field(default_factory=dict)  # normalised alias -> task name
    source: str = "<memory>"

    @classmethod
    def from_json(cls, path: str | Path) -> PromptSet:
        path = Path(path).expanduser()
        if not path.is_file():
            raise PromptSetError(
                f"Prompt set '{path}' does not exist; pass a JSON file mapping task names to videos."
            )
        try:
            raw = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise PromptSetError(f"Prompt set '{path}' is not valid JSON ({err}).") from err
        if not isinstance(raw, dict) or not raw:
            raise PromptSetError(
                f"Prompt set '{path}' must be a non-empty JSON object mapping task names to videos."
            )
        videos: dict[str, list[Path]] = {}
        aliases: dict[str, str] = {}
        for task, entry in raw.items():
            names: list[str] = []
            if isinstance(entry, str):
                files = [entry]
            elif isinstance(entry, list):
                files = entry
            elif isinstance(entry, dict) and "videos" in entry:
                files = entry["videos"] if isinstance(entry["videos"], list) else [entry["videos"]]
                names = list(entry.get("aliases", []))
            else:
                raise PromptSetError(
                    f"Prompt set '{path}': the entry for '{task}' must be a path, a list of paths, or "
                    "{'videos': [...], 'aliases': [...]}."
                )
            if not files or not all(isinstance(f, str) for f in files):
                raise PromptSetError(f"Prompt set '{path}': task '{task}' lists no video paths.")
            videos[task] = [(path.parent / f) for f in files]
            for name in [task, *names]:
                aliases[_normalise(name)] = task
        return cls(videos=videos, aliases=aliases, source=str(path))

    def resolve_task(self, task: str) -> str:
        name = self.aliases.get(_normalise(task))
        if name is None:
            raise PromptSetError(
                f"No prompt video for task '{task}' in prompt set {self.source}; it has prompts for "
                f"{sorted(self.videos)}. Add an entry (or an alias) for this task."
            )
        return name

    def video_for(self, task: str, index: int = 0) -> Path:
        name = self.resolve_task(task)
        files = self.videos[name]
        if index >= len(files):
            raise PromptSetError(
                f"prompt_index={index} but prompt set {self.source} has only {len(files)} video(s) for '{name}'."
            )
        return files[index]
