"""The manifest of a multi-frame ``warpwater render`` job, for ``--resume``.

A job (``--resume`` or ``--workers``) writes ``IMG.render.json`` beside its frames before the first
frame: the SHA-256 of the scene file's bytes and every option that changes a pixel (size, times,
device type, shading and output options; not ``--workers``, ``--ray-address``, ``--quiet``).
``--resume`` keeps the frames that exist (each was written atomically, so an existing frame is a
complete one) and renders the others, after checking that the scene's hash and the options are
those of the manifest: a changed scene or option is refused by name, since its frames would not
belong to one animation. Layers the scene references are not hashed (only the file given).
"""

from __future__ import annotations

import hashlib
import json
import os

from ..core import WarpwaterError, write_atomic

MANIFEST_SUFFIX = ".render.json"
MANIFEST_VERSION = 1


def manifest_path(out: str) -> str:
    """The manifest beside the frames of ``--out`` ``out``: ``out`` + :data:`MANIFEST_SUFFIX`."""
    return os.fspath(out) + MANIFEST_SUFFIX


def scene_digest(path: str) -> str:
    """SHA-256 (hex) of the bytes of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _flag(key: str) -> str:
    return "--" + key.replace("_", "-")


def _read(path: str) -> dict:
    try:
        with open(path, encoding="utf-8") as f:
            old = json.load(f)
    except (OSError, ValueError) as exc:
        raise WarpwaterError(f"--resume: cannot read the manifest {path!r} ({exc}); remove it, or run "
                             f"without --resume to render every frame again") from None
    if not isinstance(old, dict) or old.get("version") != MANIFEST_VERSION or not isinstance(old.get("options"), dict):
        raise WarpwaterError(f"--resume: {path!r} is not a warpwater render manifest of version "
                             f"{MANIFEST_VERSION}; remove it, or run without --resume")
    return old


def start_job(out: str, scene: str, options: dict, targets: list[str], resume: bool, write: bool) -> list[int]:
    """The frame indices still to render (all of them unless ``resume``); with ``write``, the
    manifest of this job is written (atomically) first. Raises WarpwaterError when ``resume``
    finds a manifest of another scene or other options, or frames without a manifest."""
    record = {"version": MANIFEST_VERSION, "scene_sha256": scene_digest(scene),
              "options": json.loads(json.dumps(options))}  # as read back: tuples become lists
    path = manifest_path(out)
    done = [k for k, t in enumerate(targets) if os.path.isfile(t)] if resume else []
    if resume and os.path.exists(path):
        old = _read(path)
        if old.get("scene_sha256") != record["scene_sha256"]:
            raise WarpwaterError(f"--resume: the scene {scene!r} changed since the frames were written (its "
                                 f"SHA-256 is not the one in {path!r}); run without --resume to render every frame")
        opts, before = record["options"], old["options"]
        changed = sorted(k for k in set(opts) | set(before) if opts.get(k) != before.get(k))
        if changed:
            what = ", ".join(f"{_flag(k)} {before.get(k)!r} -> {opts.get(k)!r}" for k in changed[:4])
            raise WarpwaterError(f"--resume: options changed since the frames were written ({what}; manifest "
                                 f"{path!r}); give the same options, or run without --resume")
    elif done:
        raise WarpwaterError(f"--resume: {len(done)} frame(s) such as {targets[done[0]]!r} exist but no manifest "
                             f"{path!r} says what made them; run without --resume to render every frame")
    if write:
        text = json.dumps(record, indent=1, sort_keys=True) + "\n"

        def writer(tmp):
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)

        write_atomic(path, writer, "--out")
    return [k for k in range(len(targets)) if k not in set(done)]
