"""Labelled human videos for training the task similarity (paper III-D): one reader, two sources.

- :func:`load_human_videos` reads our generated Something-Something stand-in (built by
  ``python -m dataset_builders.build_human_videos``), a Hugging Face dataset, from a local folder or a
  Hub repo id; :func:`push_to_hub` publishes such a folder.
- :func:`load_ssv2` reads real Something-Something-v2 from its official download layout (webm videos
  plus the labels json files), for a subset of classes chosen by name.

Both return map-style datasets whose items are dicts with ``frames`` (uint8 (T, H, W, 3)), ``label``
(an index into the dataset's ``classes``), ``class_name`` (the SSv2 template), ``ssv2_id`` and
``video_id``. Label and frames of an item always come from the same record, so they cannot slip out of
alignment, whatever is skipped.

Class names are SSv2's templates exactly. DVD's README calls class 93 "Moving something from left to
right"; SSv2's template for id 93 is "Pushing something from left to right" (94 its opposite), which is
what DVD pairs with turning the TableTop faucet right. :func:`canonical_class_name` accepts both.
"""

from __future__ import annotations

import json
import warnings
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

# SSv2 labels.json ids of the classes the generator produces (the official file maps name -> id string)
SSV2_CLASS_IDS: dict[str, int] = {
    "Closing something": 5,
    "Lifting something up completely without letting it drop down": 27,
    "Moving something away from the camera": 41,
    "Moving something towards the camera": 44,
    "Opening something": 46,
    "Poking something so it slightly moves": 55,
    "Poking something so lightly that it doesn't or almost doesn't move": 56,
    "Pretending to close something without actually closing it": 66,
    "Pretending to open something without actually opening it": 67,
    "Pretending to pick something up": 68,
    "Pretending to poke something": 69,
    "Pushing something from left to right": 93,
    "Pushing something from right to left": 94,
}

# robot task (``--env.task``) -> the SSv2 class a human prompt for it shows (DVD's pairing: 5, 41, 93)
ROBOT_TASK_CLASSES: dict[str, str] = {
    "close_drawer": "Closing something",
    "push_cup_forward": "Moving something away from the camera",
    "turn_faucet_right": "Pushing something from left to right",
    "open_drawer": "Opening something",
    "push_cup_left": "Pushing something from right to left",
    "turn_faucet_left": "Pushing something from right to left",
}

CLASS_ALIASES: dict[str, str] = {
    "Moving something from left to right": "Pushing something from left to right",
    "Moving something from right to left": "Pushing something from right to left",
}

SPLITS = ("train", "validation", "prompts_wild", "prompts_workspace")
INFO_FILE = "human_videos.json"  # written next to the data by dataset_builders/human_videos/writer.py
ON_ERROR = ("skip", "raise")


def canonical_class_name(name: str) -> str:
    """SSv2 template for ``name``: brackets dropped ("Closing [something]"), known aliases resolved."""
    plain = name.replace("[", "").replace("]", "").strip()
    return CLASS_ALIASES.get(plain, plain)


class HumanVideoDataset(Sequence):
    """Generated human videos of one split; items are dicts (see the module docstring).

    Extra item fields: ``split``, ``robot_task`` ("" outside prompt splits), ``tier`` ("wild" or
    "workspace"), ``style`` and ``params`` (the generation parameters, dicts) and ``outcome``.
    """

    def __init__(
        self, hf_dataset: Any, classes: list[str], split: str, source: str, info: dict | None = None
    ):
        self.hf = hf_dataset
        self.classes = classes
        self.split = split
        self.source = source
        self.info = info or {}
        self._index = {c: i for i, c in enumerate(classes)}

    def __len__(self) -> int:
        return len(self.hf)

    def __getitem__(self, i: int) -> dict:
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        return self._item(self.hf[int(i) % len(self)])

    def __iter__(self) -> Iterator[dict]:
        for row in self.hf:
            yield self._item(row)

    def _item(self, row: dict) -> dict:
        frames = np.frombuffer(row["frames"], dtype=np.uint8).reshape(row["shape"]).copy()  # (T, H, W, 3)
        name = str(row["class_name"])
        return {
            "frames": frames,
            "label": self._index[name],
            "class_name": name,
            "ssv2_id": int(row["ssv2_id"]),
            "video_id": str(row["video_id"]),
            "split": str(row["split"]),
            "robot_task": str(row["robot_task"]),
            "tier": str(row["tier"]),
            "style": json.loads(row["style"]),
            "params": json.loads(row["params"]),
            "outcome": json.loads(row["outcome"]),
        }

    @property
    def labels(self) -> np.ndarray:
        """(N,) label ids without decoding any frames."""
        return np.array([self._index[c] for c in self.hf["class_name"]], dtype=np.int64)


def read_dataset_info(path_or_repo_id: str, revision: str | None = None) -> dict:
    """The dataset's ``human_videos.json`` (counts, classes, build config, ``agent_agnostic``); {} if absent."""
    local = Path(path_or_repo_id)
    if local.is_dir():
        f = local / INFO_FILE
        return json.loads(f.read_text()) if f.exists() else {}
    try:
        from huggingface_hub import hf_hub_download

        f = hf_hub_download(path_or_repo_id, INFO_FILE, repo_type="dataset", revision=revision)
        return json.loads(Path(f).read_text())
    except Exception:  # an info file is optional; classes are then read from the rows
        return {}


def load_human_videos(
    path_or_repo_id: str | Path,
    split: str = "train",
    classes: list[str] | None = None,
    revision: str | None = None,
    cache_dir: str | None = None,
) -> HumanVideoDataset:
    """One split of a generated human-video dataset, from a local folder or a Hub dataset repo id.

    Args:
        path_or_repo_id: a folder written by ``dataset_builders.build_human_videos`` or a Hub repo id.
        split: "train", "validation", "prompts_wild", "prompts_workspace" (or "train_workspace").
        classes: keep only these classes (SSv2 names, aliases accepted); labels then index this list.
            Default: the dataset's classes in its own order.
        revision, cache_dir: passed to ``datasets.load_dataset``.
    """
    import datasets

    source = str(path_or_repo_id)
    info = read_dataset_info(source, revision)
    local = Path(source)
    if local.is_dir():
        files = sorted((local / "data").glob(f"{split}-*.parquet"))
        if not files:
            found = sorted({p.name.split("-")[0] for p in (local / "data").glob("*.parquet")})
            raise ValueError(f"{source}: no split {split!r}; splits found: {found}")
        ds = datasets.load_dataset(
            "parquet", data_files={split: [str(f) for f in files]}, split=split, cache_dir=cache_dir
        )
    else:
        ds = datasets.load_dataset(source, split=split, revision=revision, cache_dir=cache_dir)
    all_classes = list(
        info.get("classes") or sorted(set(ds["class_name"]), key=lambda c: SSV2_CLASS_IDS.get(c, 999))
    )
    if classes is not None:
        wanted = [canonical_class_name(c) for c in classes]
        unknown = [c for c in wanted if c not in all_classes]
        if unknown:
            raise ValueError(f"classes {unknown} are not in {source}; it has {all_classes}")
        keep = set(wanted)
        ds = ds.filter(lambda names: [n in keep for n in names], input_columns="class_name", batched=True)
        all_classes = wanted
    return HumanVideoDataset(ds, all_classes, split, source, info)


def push_to_hub(
    folder: str | Path,
    repo_id: str,
    private: bool = False,
    token: str | None = None,
    revision: str | None = None,
    commit_message: str = "Upload human videos",
) -> str:
    """Publish a built dataset folder (parquet shards, card, info) as a Hub dataset repo -> its URL.

    ``load_human_videos(repo_id, split=...)`` then reads it back.
    """
    from huggingface_hub import HfApi

    folder = Path(folder)
    if not (folder / INFO_FILE).exists() or not (folder / "data").is_dir():
        raise ValueError(f"{folder} is not a finished human-video dataset (no {INFO_FILE} or data/)")
    api = HfApi(token=token)
    api.create_repo(repo_id, repo_type="dataset", private=private, exist_ok=True)
    api.upload_folder(
        folder_path=str(folder),
        repo_id=repo_id,
        repo_type="dataset",
        revision=revision,
        commit_message=commit_message,
        allow_patterns=["README.md", INFO_FILE, "build_config.json", "data/*"],
    )
    return f"https://huggingface.co/datasets/{repo_id}"


# ---------------------------------------------------------------- real Something-Something-v2


class VideoDecodeError(RuntimeError):
    """A video file exists but cannot be decoded into frames."""


_LABEL_FILES = ("labels.json", "something-something-v2-labels.json")
_VIDEO_DIRS = ("20bn-something-something-v2", "videos", ".")


def _find(root: Path, dirs: tuple[str, ...], names: tuple[str, ...]) -> Path | None:
    for d in dirs:
        for n in names:
            if (root / d / n).exists():
                return root / d / n
    return None


def decode_video(
    path: Path, num_frames: int | None = None, size: tuple[int, int] | None = None
) -> np.ndarray:
    """Frames of a video file as uint8 (T, H, W, 3), optionally ``num_frames`` evenly spaced and resized to
    ``size`` (H, W). Raises :class:`VideoDecodeError` for an unreadable file or one without frames."""
    import av

    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            kw = {"height": size[0], "width": size[1]} if size else {}
            frames = [f.to_ndarray(format="rgb24", **kw) for f in container.decode(stream)]
    except (av.error.FFmpegError, IndexError, ValueError, OSError) as e:
        raise VideoDecodeError(f"{path}: cannot decode ({type(e).__name__}: {e})") from e
    if not frames:
        raise VideoDecodeError(f"{path}: no frames")
    video = np.stack(frames).astype(np.uint8)
    if num_frames is not None:
        video = video[np.round(np.linspace(0, len(video) - 1, num_frames)).astype(int)]
    return video


class SSv2Dataset(Sequence):
    """Real SSv2 videos of chosen classes; items as in the module docstring, decoded on access.

    ``skipped`` counts the records left out at load time (``missing_video``, ``unknown_label``,
    ``bad_record``) and, in skip mode, the videos that failed to decode (``corrupt_video``);
    ``skipped_ids`` lists their video ids.
    """

    def __init__(
        self,
        records: list[dict],
        classes: list[str],
        on_error: str,
        num_frames: int | None,
        size: tuple[int, int] | None,
        skipped: Counter,
        skipped_ids: dict[str, list[str]],
    ):
        self.records = records
        self.classes = classes
        self.on_error = on_error
        self.num_frames = num_frames
        self.size = size
        self.skipped = skipped
        self.skipped_ids = skipped_ids
        self._bad: set[int] = set()

    def __len__(self) -> int:
        return len(self.records)

    @property
    def labels(self) -> np.ndarray:
        return np.array([r["label"] for r in self.records], dtype=np.int64)

    def _load(self, i: int) -> dict:
        r = self.records[i]
        frames = decode_video(r["path"], self.num_frames, self.size)
        return {k: v for k, v in r.items() if k != "path"} | {"frames": frames}

    def _skip(self, i: int, err: VideoDecodeError) -> None:
        if i not in self._bad:
            self._bad.add(i)
            vid = self.records[i]["video_id"]
            self.skipped["corrupt_video"] += 1
            self.skipped_ids.setdefault("corrupt_video", []).append(vid)
            warnings.warn(
                f"SSv2: skipping corrupt video {vid} ({self.skipped['corrupt_video']} so far): {err}",
                stacklevel=3,
            )

    def __getitem__(self, i: int) -> dict:
        """Item ``i``; in skip mode a corrupt video is replaced by the next decodable one (its own label)."""
        n = len(self)
        if not -n <= i < n:
            raise IndexError(i)
        i = int(i) % n
        for k in range(n):
            j = (i + k) % n
            if j in self._bad:
                continue
            try:
                return self._load(j)
            except VideoDecodeError as e:
                if self.on_error == "raise":
                    raise
                self._skip(j, e)
        raise VideoDecodeError("SSv2: no decodable video left")

    def __iter__(self) -> Iterator[dict]:
        """Every decodable item once, in order (skip mode drops corrupt videos with a counted warning)."""
        for i in range(len(self)):
            if i in self._bad:
                continue
            try:
                yield self._load(i)
            except VideoDecodeError as e:
                if self.on_error == "raise":
                    raise
                self._skip(i, e)


def load_ssv2(
    root: str | Path,
    classes: list[str],
    split: str = "train",
    on_error: str = "skip",
    num_frames: int | None = None,
    size: tuple[int, int] | None = None,
    videos_dir: str | Path | None = None,
    labels_dir: str | Path | None = None,
) -> SSv2Dataset:
    """Real Something-Something-v2 from its official layout, restricted to ``classes`` (SSv2 names).

    Layout (as downloaded and extracted): ``<root>/20bn-something-something-v2/<id>.webm`` and
    ``<root>/labels/{labels,train,validation}.json`` (also accepted: the ``something-something-v2-*.json``
    names, the json files directly in ``root``, a ``videos`` folder; or pass ``videos_dir`` /
    ``labels_dir``). ``labels.json`` maps template -> id string; the split files list records with
    "id", "label", "template", "placeholders".

    Args:
        classes: SSv2 templates to keep (brackets and DVD's aliases accepted); ``label`` indexes this list.
        split: "train" or "validation".
        on_error: "skip" leaves out records whose video is missing or whose template is not in
            labels.json, and corrupt videos when read, each with a counted warning; "raise" fails with a
            clear error on the first such record.
        num_frames: sample this many evenly spaced frames per video (default: all).
        size: resize frames to (H, W) (default: as stored).
    """
    if on_error not in ON_ERROR:
        raise ValueError(f"on_error={on_error!r}; choose one of {ON_ERROR}")
    root = Path(root)
    ldir = Path(labels_dir) if labels_dir else None
    label_file = _find(ldir, (".",), _LABEL_FILES) if ldir else _find(root, ("labels", "."), _LABEL_FILES)
    split_names = (f"{split}.json", f"something-something-v2-{split}.json")
    split_file = _find(ldir, (".",), split_names) if ldir else _find(root, ("labels", "."), split_names)
    if label_file is None or split_file is None:
        raise FileNotFoundError(
            f"{root}: SSv2 labels not found (need labels.json and {split}.json under "
            f"{root}/labels or {root}, or pass labels_dir)"
        )
    vdir = (
        Path(videos_dir)
        if videos_dir
        else next(
            (root / d for d in _VIDEO_DIRS if (root / d).is_dir() and any((root / d).glob("*.webm"))),
            root / _VIDEO_DIRS[0],
        )
    )
    label_ids = {canonical_class_name(k): int(v) for k, v in json.loads(label_file.read_text()).items()}
    wanted = [canonical_class_name(c) for c in classes]
    unknown = [c for c in wanted if c not in label_ids]
    if unknown:
        raise ValueError(f"classes {unknown} are not in {label_file} ({len(label_ids)} classes)")
    index = {c: i for i, c in enumerate(wanted)}
    skipped: Counter[str] = Counter()
    skipped_ids: dict[str, list[str]] = {}
    records: list[dict] = []

    def bad(reason: str, vid: str, msg: str) -> None:
        if on_error == "raise":
            raise ValueError(f"SSv2 {split_file.name}: record {vid}: {msg}")
        skipped[reason] += 1
        skipped_ids.setdefault(reason, []).append(vid)

    for rec in json.loads(split_file.read_text()):
        vid = str(rec.get("id", "?"))
        if "id" not in rec or "template" not in rec:
            bad("bad_record", vid, f"missing 'id' or 'template' in {rec}")
            continue
        name = canonical_class_name(rec["template"])
        if name not in label_ids:
            bad("unknown_label", vid, f"template {rec['template']!r} is not in {label_file.name}")
            continue
        if name not in index:
            continue  # a class we did not ask for
        path = vdir / f"{vid}.webm"
        if not path.exists():
            bad("missing_video", vid, f"video {path} does not exist")
            continue
        records.append(
            {
                "video_id": vid,
                "label": index[name],
                "class_name": name,
                "ssv2_id": label_ids[name],
                "text": rec.get("label", ""),
                "placeholders": rec.get("placeholders", []),
                "path": path,
            }
        )
    if skipped:
        warnings.warn(
            f"load_ssv2({root}, split={split!r}): skipped {sum(skipped.values())} records: "
            + ", ".join(f"{k}={v}" for k, v in sorted(skipped.items())),
            stacklevel=2,
        )
    return SSv2Dataset(records, wanted, on_error, num_frames, size, skipped, skipped_ids)
