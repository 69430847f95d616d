"""Weights on disk and the inference helper the planners use (SPEC §9 "Weights").

**Files.** ``NAME.safetensors`` holds the tensors (``actor.*`` and ``critic.*``); the sidecar
``NAME.json`` beside it holds::

    {"format": "alcon.weights/1", "kind": "on", "architecture": {"actor": {...}, "critic": {...}},
     "validation": {"median_m": .., "mean_m": .., "p90_m": .., "rms_m": .., "rms_x_m": .., "rms_y_m": .., "n": 500},
     "validation_clean": {...the same on un-augmented maps...},
     "config": {...TrainConfig...}, "train_time_s": .., "data_time_s": .., "history": [...],
     "torch_version": "..", "alcon_version": "..", "created_utc": "..", "sha256": "<of the .safetensors file>"}

Both are written atomically by :func:`alcon._io.atomic_write_bytes` (temporary file in the same
folder, then rename; the usual ``0o666`` less the umask), the folder created first if need be.

**Loading never unpickles.** :func:`load_model` reads the file's bytes once, checks their SHA-256
against the sidecar, and only then parses them with :func:`safetensors.torch.load` (a flat tensor
format; ``torch.load`` is never called). A mismatch, a missing sidecar or a corrupt file raises
:class:`~alcon.errors.AlconError` naming the file. Every call re-reads and re-hashes both files (a
few kB); the parsed modules are cached by content (sha256), so planners may call it per episode and
an edited file or sidecar is never served from the cache.

**Shipped weights** live in this package's ``weights/`` folder (``on`` and ``alc``); ``load_model("on")``
finds them through :mod:`importlib.resources`. The folder is package *data* and must stay without an
``__init__.py``: a regular package of that name would shadow this module.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import threading
from dataclasses import asdict
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon._extras import require
from alcon._io import atomic_write_bytes, read_bytes
from alcon.errors import AlconError

FORMAT = "alcon.weights/1"
KINDS = ("on", "alc")

_cache: dict[tuple[str, str, str], tuple[Any, dict[str, Any]]] = {}
_cache_lock = threading.Lock()


def sidecar_path(path: str | Path) -> Path:
    """``NAME.json`` beside ``NAME.safetensors``."""
    p = Path(path)
    return p.with_suffix(".json")


def save_model(path: str | Path, result: Any) -> Path:
    """Write a :class:`~alcon.learning.train.TrainResult`'s networks and sidecar; returns the path."""
    require("torch", "learn")
    st = require("safetensors.torch", "learn")
    import torch

    import alcon

    path = Path(path)
    if path.suffix != ".safetensors":
        raise AlconError("weights file must end in .safetensors", source=path)
    tensors = {f"actor.{k}": v.detach().contiguous().cpu() for k, v in result.actor.state_dict().items()}
    tensors.update({f"critic.{k}": v.detach().contiguous().cpu() for k, v in result.critic.state_dict().items()})
    arch = {"actor": result.actor.architecture(), "critic": result.critic.architecture()}
    data = st.save(tensors, metadata={"format": FORMAT, "kind": result.config.kind, "architecture": json.dumps(arch)})
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, data)
    sidecar = {
        "format": FORMAT,
        "kind": result.config.kind,
        "architecture": arch,
        "validation": result.validation,
        "validation_clean": getattr(result, "validation_clean", {}),
        "config": asdict(result.config),
        "workspaces": getattr(result, "workspaces", ""),
        "train_time_s": round(float(result.train_time_s), 2),
        "data_time_s": round(float(result.data_time_s), 2),
        "history": result.history,
        "torch_version": torch.__version__,
        "alcon_version": alcon.__version__,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "sha256": hashlib.sha256(data).hexdigest(),
    }
    atomic_write_bytes(sidecar_path(path), (json.dumps(sidecar, indent=1, sort_keys=False) + "\n").encode())
    return path


def _locate(kind_or_path: str | Path) -> tuple[Any, Any, str]:
    """(weights resource, sidecar resource, display name) for a kind or a path."""
    if isinstance(kind_or_path, str) and kind_or_path in KINDS:
        folder = resources.files("alcon.learning") / "weights"
        weights = folder / f"{kind_or_path}.safetensors"
        return weights, folder / f"{kind_or_path}.json", str(weights)
    p = Path(kind_or_path)
    return p, sidecar_path(p), str(p)


def read_sidecar(kind_or_path: str | Path) -> dict[str, Any]:
    """The sidecar of shipped weights (``"on"``, ``"alc"``) or of a weights file."""
    _, side, name = _locate(kind_or_path)
    try:
        doc = json.loads(side.read_bytes())
    except FileNotFoundError:
        raise AlconError("weights sidecar (.json) not found", source=str(side)) from None
    except (OSError, ValueError) as err:
        raise AlconError(f"unreadable weights sidecar ({' '.join(str(err).split())})", source=str(side)) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise AlconError(f"not an {FORMAT} sidecar", source=str(side))
    return doc


def load_model(kind_or_path: str | Path = "on", part: str = "actor") -> tuple[Any, dict[str, Any]]:
    """``(module in eval mode, sidecar dict)`` of the shipped ``"on"``/``"alc"`` weights or a file.

    ``part`` is ``"actor"`` (the subgoal regressor) or ``"critic"``. The file's SHA-256 is checked
    against the sidecar before it is parsed; nothing is unpickled.
    """
    require("torch", "learn")
    st = require("safetensors.torch", "learn")
    from alcon.learning import models

    if part not in ("actor", "critic"):
        raise ValueError(f"part must be 'actor' or 'critic', not {part!r}")
    weights, _side, name = _locate(kind_or_path)
    sidecar = read_sidecar(kind_or_path)
    data = read_bytes(weights, "weights file")
    digest = hashlib.sha256(data).hexdigest()
    if digest != sidecar.get("sha256"):
        raise AlconError(
            f"weights checksum mismatch (sha256 {digest[:12]}..., sidecar says {str(sidecar.get('sha256'))[:12]}...): "
            "the file is corrupt or not the one its sidecar describes",
            source=name,
        )
    # the files are re-read and re-hashed on every call (a few kB, microseconds); only the parsed
    # module is cached, keyed by content, so an edited file or sidecar is always checked again
    key = (digest, part, json.dumps(sidecar.get("architecture"), sort_keys=True))
    with _cache_lock:
        hit = _cache.get(key)
    if hit is not None:
        return hit[0], sidecar
    safetensors = require("safetensors", "learn")
    try:
        tensors = st.load(data)
        arch = sidecar["architecture"][part]
        module = models.build(arch)
        prefix = f"{part}."
        state = {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
        module.load_state_dict(state, strict=True)
    except (safetensors.SafetensorError, KeyError, TypeError, ValueError, RuntimeError) as err:
        raise AlconError(f"unusable weights file ({' '.join(str(err).split())})", source=name) from None
    module.eval()
    for p in module.parameters():
        p.requires_grad_(False)
    with _cache_lock:
        _cache[key] = (module, sidecar)
    return module, sidecar


class SubgoalRegressor:
    """f_ON or f_ALC at inference: score map + mapped region -> subgoal cell.

    One instance holds a preallocated input tensor, so it is not safe to share between threads; make
    one per worker. It does not change torch's thread count (planners benchmarked on one core should
    call ``torch.set_num_threads(1)`` themselves).
    """

    def __init__(self, kind_or_path: str | Path = "on") -> None:
        torch = require("torch", "learn")
        self.model, self.sidecar = load_model(kind_or_path, "actor")
        self._input = torch.zeros((1, 1, 240, 240), dtype=torch.float32)
        self._buffer: NDArray[np.float32] = self._input.numpy()[0, 0]  # shares memory with _input
        self._torch = torch

    @property
    def kind(self) -> str:
        return str(self.sidecar.get("kind"))

    @property
    def validation(self) -> dict[str, float]:
        """The sidecar's validation errors in metres."""
        return dict(self.sidecar.get("validation", {}))

    @property
    def sigma_m(self) -> float:
        """Per-axis RMS validation error (m), the σ of the inverse-variance fusion (SPEC §11)."""
        v = self.validation
        return float(np.sqrt((v["rms_x_m"] ** 2 + v["rms_y_m"] ** 2) / 2.0))

    def predict_crop(self, score_map: ArrayLike, mapped_mask: ArrayLike, resolution_m: float = 0.1) -> tuple[NDArray[np.float64], Any]:
        """The actor's raw output ``(u, v)`` and the :class:`~alcon.learning.crop.CropTransform` used."""
        from alcon.learning.crop import input_crop

        t = input_crop(score_map, mapped_mask, resolution_m)
        t.apply(score_map, out=self._buffer)
        with self._torch.inference_mode():
            uv = self.model(self._input)[0].double().numpy()
        return uv, t

    def predict_cell(self, score_map: ArrayLike, mapped_mask: ArrayLike, resolution_m: float = 0.1) -> tuple[float, float]:
        """Subgoal as float cell ``(row, col)`` of the score map's grid (may lie outside the grid)."""
        uv, t = self.predict_crop(score_map, mapped_mask, resolution_m)
        rc = t.crop_to_cell(uv)
        return float(rc[0]), float(rc[1])
