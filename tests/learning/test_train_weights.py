"""train.py and weights.py: a tiny run, the weights files, and the shipped models."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pickle
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("safetensors")

from alcon.errors import AlconError  # noqa: E402
from alcon.learning import weights  # noqa: E402
from alcon.learning.train import TrainConfig, _dihedral, add_train_arguments, generic_reward, run_train, train  # noqa: E402
from alcon.learning.weights import SubgoalRegressor, load_model  # noqa: E402

SHIPPED = Path(weights.__file__).parent / "weights"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("w") / "tiny.safetensors"
    tb = out.parent / "tb"
    cfg = TrainConfig(n_maps=48, n_val=16, epochs=1, batch_size=16, n_workspaces=2, n_val_workspaces=1,
                      progress=False, out=str(out), threads=1, tensorboard_dir=str(tb))
    result = train(cfg)
    assert result.out == out and len(result.history) == 1
    assert list(tb.glob("events.out.tfevents.*"))
    return out


def test_tiny_run_writes_weights_and_sidecar(tiny: Path) -> None:
    side = json.loads(tiny.with_suffix(".json").read_text())
    assert side["format"] == "alcon.weights/1" and side["kind"] == "on"
    for key in ("median_m", "rms_m", "rms_x_m", "rms_y_m"):
        assert side["validation"][key] >= 0
    assert side["config"]["n_maps"] == 48 and side["torch_version"] == torch.__version__
    assert len(side["sha256"]) == 64 and side["train_time_s"] > 0
    model, meta = load_model(tiny)
    assert not model.training and meta["sha256"] == side["sha256"]
    assert load_model(tiny)[0] is model  # cached per file


def test_tampered_weights_are_refused(tiny: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.safetensors"
    shutil.copy(tiny, bad)
    shutil.copy(tiny.with_suffix(".json"), bad.with_suffix(".json"))
    data = bytearray(bad.read_bytes())
    data[len(data) // 2] ^= 0x01
    bad.write_bytes(bytes(data))
    with pytest.raises(AlconError, match="checksum mismatch") as err:
        load_model(bad)
    assert str(bad) in str(err.value)


def test_corrupt_file_with_matching_checksum_is_refused(tmp_path: Path) -> None:
    import hashlib

    bad = tmp_path / "junk.safetensors"
    bad.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00not a header")
    side = {"format": "alcon.weights/1", "architecture": {"actor": {"name": "softargmax", "version": 1}},
            "sha256": hashlib.sha256(bad.read_bytes()).hexdigest()}
    bad.with_suffix(".json").write_text(json.dumps(side))
    with pytest.raises(AlconError, match="unusable weights"):
        load_model(bad)
    with pytest.raises(AlconError, match="not found"):
        load_model(tmp_path / "missing.safetensors")


def test_loading_never_unpickles(tiny: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_a: object, **_k: object) -> None:
        raise AssertionError("pickle used")

    monkeypatch.setattr(torch, "load", refuse)
    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(pickle, "Unpickler", refuse)
    fresh = tmp_path / "fresh.safetensors"  # a new path: no cache hit
    shutil.copy(tiny, fresh)
    shutil.copy(tiny.with_suffix(".json"), fresh.with_suffix(".json"))
    model, _ = load_model(fresh, part="critic")
    assert model(torch.zeros(1, 1, 240, 240)).shape == (1,)


def _hand_made_map() -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    free = np.zeros((220, 260), bool)
    free[20:200, 20:240] = True
    free[100, 20:120] = False  # a wall
    scores = np.zeros(free.shape, np.uint8)
    rr, cc = np.mgrid[0:220, 0:260]
    for (r, c), v in (((150, 80), 150), ((60, 190), 50), ((70, 100), 255)):
        disk = (rr - r) ** 2 + (cc - c) ** 2 <= 20**2
        scores[disk] = np.maximum(scores[disk], v)
    return scores, free, (70.0, 100.0)


@pytest.mark.skipif(not (SHIPPED / "on.safetensors").exists(), reason="no shipped weights")
def test_shipped_on_model_finds_the_top_disk() -> None:
    scores, free, target = _hand_made_map()
    reg = SubgoalRegressor("on")
    assert reg.kind == "on" and reg.validation["median_m"] <= 0.3 and reg.sigma_m > 0
    row, col = reg.predict_cell(scores, free, 0.1)
    assert np.hypot(row - target[0], col - target[1]) * 0.1 <= 0.5
    # the same map flipped: the prediction follows
    row, col = reg.predict_cell(scores[::-1], free[::-1], 0.1)
    assert np.hypot(row - (219 - target[0]), col - target[1]) * 0.1 <= 0.5


@pytest.mark.skipif(not (SHIPPED / "alc.safetensors").exists(), reason="no shipped weights")
def test_shipped_alc_model_finds_the_disk_even_off_the_map() -> None:
    free = np.zeros((300, 300), bool)
    free[20:120, 20:140] = True
    scores = np.zeros(free.shape, np.uint8)
    rr, cc = np.mgrid[0:300, 0:300]
    scores[(rr - 160.3) ** 2 + (cc - 170.6) ** 2 <= 400] = 255  # outside the mapped region
    reg = SubgoalRegressor("alc")
    row, col = reg.predict_cell(scores, free)
    assert np.hypot(row - 160.3, col - 170.6) * 0.1 <= 0.5


def test_dihedral_moves_targets_with_images() -> None:
    x = torch.zeros(1, 1, 240, 240)
    x[0, 0, 30, 200] = 1.0  # row 30 (v), col 200 (u)
    y = torch.tensor([[(200 + 0.5) / 240, (30 + 0.5) / 240]])
    for k in range(8):
        xk, yk = _dihedral(x, y, k)
        i, j = divmod(int(xk.flatten().argmax()), 240)
        assert yk[0].tolist() == pytest.approx([(j + 0.5) / 240, (i + 0.5) / 240])


def test_generic_reward() -> None:
    scores = np.zeros((100, 100), np.uint8)
    scores[40:60, 40:60] = 255
    assert generic_reward(scores, (50, 50)) == pytest.approx(0.001 * 400)
    assert generic_reward(scores, (0, 0)) == 0.0


def test_cli_arguments_and_bad_output(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    add_train_arguments(parser)
    args = parser.parse_args(["alc", "--maps", "10", "--epochs", "2", "--seed", "3", "--out", str(tmp_path / "x.bin")])
    assert (args.kind, args.maps, args.epochs, args.seed) == ("alc", 10, 2, 3)
    assert all(a.help for a in parser._actions)
    with pytest.raises(AlconError, match="safetensors"):
        run_train(args)


def test_sidecar_edited_after_a_load_is_checked_again(tiny: Path, tmp_path: Path) -> None:
    path = tmp_path / "edited.safetensors"
    shutil.copy(tiny, path)
    shutil.copy(tiny.with_suffix(".json"), path.with_suffix(".json"))
    load_model(path)
    doc = json.loads(path.with_suffix(".json").read_text())
    doc["sha256"] = "0" * 64
    path.with_suffix(".json").write_text(json.dumps(doc))
    with pytest.raises(AlconError, match="checksum mismatch"):
        load_model(path)


def test_save_model_writes_atomically_into_a_new_folder(tiny: Path, tmp_path: Path) -> None:
    actor, side = load_model(tiny, "actor")
    critic, _ = load_model(tiny, "critic")
    result = SimpleNamespace(actor=actor, critic=critic, config=TrainConfig(), validation=side["validation"],
                             history=[], train_time_s=1.0, data_time_s=0.5)
    out = tmp_path / "new" / "folder" / "copy.safetensors"
    old = os.umask(0o027)
    try:
        assert weights.save_model(out, result) == out
    finally:
        os.umask(old)
    # The folder is made; both files are whole, with open()'s mode (0o666 less the umask 0o027:
    # 0o640), and no temporary .copy.*.tmp is left beside them.
    assert sorted(p.name for p in out.parent.iterdir()) == ["copy.json", "copy.safetensors"]
    assert {p.stat().st_mode & 0o777 for p in out.parent.iterdir()} == {0o640}
    copy, meta = load_model(out)
    assert meta["sha256"] == hashlib.sha256(out.read_bytes()).hexdigest()
    assert all(torch.equal(a, b) for a, b in zip(copy.state_dict().values(), actor.state_dict().values(), strict=True))
