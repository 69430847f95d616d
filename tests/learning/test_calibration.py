"""calibration.py: the σ table from hand-made errors, σ²_ALC(K), the file's hash, and the fallback (SPEC §11)."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.learning.calibration import (
    Calibration,
    CalibrationBin,
    CalibrationWarning,
    axis_rms_m,
    calibration_document,
    calibration_or_fallback,
    calibration_table,
    load_calibration,
    write_calibration,
)
from alcon.learning.fusion import FusionConfig, resolve_fusion, w_alc_calibrated
from alcon.learning.weights import read_sidecar

NAN = math.nan
BINS = ((0.5, 1.0), (1.0, 2.0))
# K, p_ON − PVP, p_ALC − PVP, episode, explored area (m²), one row per decision
DECISIONS = [
    (0.8, (3.0, 4.0), (0.3, 0.4), 0, 10.0),
    (0.8, (0.0, 2.0), (NAN, NAN), 0, 20.0),
    (1.5, (1.0, 1.0), (1.0, 0.0), 1, 30.0),
    (1.5, (NAN, NAN), (0.0, -1.0), 1, 40.0),
    (2.0, (-2.0, 0.0), (2.0, 2.0), 2, 50.0),  # K = 2 m: the last bin is closed
    (0.3, (9.0, 9.0), (9.0, 9.0), 3, 60.0),  # K outside the bins: in the pooled σ_ON only
]


def table_of(rows=DECISIONS, bins=BINS) -> dict:
    k, on, alc, ep, area = zip(*rows, strict=True)
    return calibration_table(k, on, alc, ep, area, bins)


def models() -> dict:
    return {kind: {"sha256": read_sidecar(kind)["sha256"]} for kind in ("on", "alc")}


def calibration(points: list[tuple[float, float]], sigma_on_m: float = 2.0) -> Calibration:
    """A calibration whose bins put excess δ at mean K (the other fields do not enter the rule)."""
    bins = tuple(CalibrationBin(0.0, 1.0, 100, k, k * k / 4, 0.0, d) for k, d in points)
    return Calibration(sigma_on_m, bins, "0" * 64, "hand", {})


def test_axis_rms_is_per_axis() -> None:
    assert axis_rms_m([[3.0, 4.0]]) == pytest.approx(math.sqrt(12.5))  # (9 + 16) / 2
    assert math.isnan(axis_rms_m(np.zeros((0, 2))))


def test_table_on_hand_made_points() -> None:
    t = table_of()
    # σ_ON over every decision with a p_ON: (12.5 + 2 + 1 + 2 + 81) / 5
    assert t["sigma_on_m"] == pytest.approx(math.sqrt(98.5 / 5))
    assert (t["n_on"], t["decisions"], t["episodes"]) == (5, 6, 4)
    b0, b1 = t["bins"]
    # K 0.5–1: one p_ALC, (0.09 + 0.16) / 2 = 0.125 against K²/4 = 0.16; two p_ON, (12.5 + 2) / 2
    assert (b0["n"], b0["episodes"], b0["n_on"]) == (1, 1, 2)
    assert b0["k_mean_m"] == pytest.approx(0.8)
    assert b0["prior_var_m2"] == pytest.approx(0.16)
    assert b0["sigma_alc_m"] == pytest.approx(math.sqrt(0.125))
    assert b0["excess_var_m2"] == pytest.approx(0.125 - 0.16)
    assert b0["sigma_on_m"] == pytest.approx(math.sqrt(7.25))
    # K 1–2: p_ALC per-axis squares 0.5, 0.5, 4; K²/4 0.5625, 0.5625, 1
    assert (b1["n"], b1["episodes"], b1["n_on"]) == (3, 2, 2)
    assert b1["k_mean_m"] == pytest.approx(5 / 3)
    assert b1["prior_var_m2"] == pytest.approx(2.125 / 3)
    assert b1["sigma_alc_m"] == pytest.approx(math.sqrt(5 / 3))
    assert b1["excess_var_m2"] == pytest.approx(5 / 3 - 2.125 / 3)
    assert b1["sigma_on_m"] == pytest.approx(math.sqrt(1.5))  # (1 + 2) / 2
    # explored-area terciles (equal counts): 10–26.7, 26.7–43.3, 43.3–60 m²
    area = t["by_explored_area"]
    assert [a["n_on"] for a in area] == [2, 1, 2] and [a["n_alc"] for a in area] == [1, 2, 2]
    assert area[0]["sigma_on_m"] == pytest.approx(math.sqrt(7.25))
    assert area[2]["sigma_alc_m"] == pytest.approx(math.sqrt((4 + 81) / 2))


def test_an_empty_bin_is_null_not_nan() -> None:
    t = table_of(bins=((0.5, 1.0), (1.0, 2.0), (2.5, 3.0)))
    empty = t["bins"][2]
    assert empty["n"] == 0 and empty["sigma_alc_m"] is None and empty["excess_var_m2"] is None
    json.dumps(t, allow_nan=False)


def test_alc_variance_is_the_running_max_of_the_prior_spread_plus_excess() -> None:
    # δ = 0 at K = 1 m, −1.5 at K = 2 m: K²/4 + δ is 0.25 at 1 m but −0.5 at 2 m, so the running
    # maximum holds 0.25 until K²/4 − 1.5 = 0.25, at K = √7 m.
    cal = calibration([(1.0, 0.0), (2.0, -1.5)])
    k = np.array([0.0, 0.5, 1.0, 1.5, 2.0, math.sqrt(7.0), 3.0])
    assert cal.alc_variance_m2(k) == pytest.approx([0.0, 0.0625, 0.25, 0.25, 0.25, 0.25, 0.75])
    assert cal.sigma_alc_m(3.0) == pytest.approx(math.sqrt(0.75))
    # δ beyond the outer bins is constant; a negative total is floored at 0
    low = calibration([(1.0, -1.0)])
    assert low.alc_variance_m2(np.array([0.0, 1.0, 3.0])) == pytest.approx([0.0, 0.0, 1.25])


def test_w_alc_is_the_inverse_variance_of_the_table() -> None:
    cal = calibration([(1.0, 0.0), (3.0, 0.5)], sigma_on_m=2.0)
    # K = 1: σ²_ALC = 0.25, w = 4 / 4.25; K = 2: 1 + 0.25 = 1.25, w = 4 / 5.25
    assert w_alc_calibrated(1.0, cal) == pytest.approx(4 / 4.25)
    assert w_alc_calibrated(2.0, cal) == pytest.approx(4 / 5.25)
    assert FusionConfig().w_alc(2.0, cal) == pytest.approx(4 / 5.25)
    assert FusionConfig(sigma_on_m=1.0).w_alc(2.0, cal) == pytest.approx(1 / 2.25)


@pytest.mark.parametrize("seed", range(5))
def test_w_alc_is_non_increasing_for_any_table(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k_mean = np.sort(rng.uniform(0.5, 6.0, size=4))
    cal = calibration(list(zip(k_mean, rng.uniform(-8.0, 3.0, size=4), strict=True)), sigma_on_m=float(rng.uniform(0.5, 5.0)))
    w = np.asarray(w_alc_calibrated(np.linspace(0.0, 10.0, 1001), cal))
    assert np.all(np.diff(w) <= 1e-12) and np.all((w >= 0) & (w <= 1))


def test_the_shipped_calibration_loads_and_gives_a_non_increasing_weight() -> None:
    cal = load_calibration()  # checked: hash and the shipped weights' sha256
    assert cal.sigma_on_m > 1.0  # metres: how far f_ON's point lies from the PVP, not the CNN's centimetres
    w = np.asarray(FusionConfig().w_alc(np.linspace(0.0, 6.0, 601), cal))
    assert np.all(np.diff(w) <= 1e-12) and w[-1] > 0.05
    assert cal.document["provenance"]["models"] == models()


def forty_each() -> dict:
    """40 decisions at K = 0.8 m (p_ALC off by (0.4, 0.4), i.e. exactly K²/4 per axis) and 40 at
    K = 1.5 m (off by (1, 1): 1 per axis, 0.4375 over K²/4 = 0.5625); p_ON off by (2, 0) everywhere."""
    rows = [(0.8, (2.0, 0.0), (0.4, 0.4), i, 10.0) for i in range(40)]
    rows += [(1.5, (0.0, -2.0), (1.0, -1.0), 40 + i, 20.0) for i in range(40)]
    return table_of(rows)


def write_doc(path: Path, table: dict | None = None, **provenance: object) -> Path:
    return write_calibration(path, calibration_document(forty_each() if table is None else table, {"models": models(), **provenance}))


def test_round_trip_gives_the_hand_computed_weight(tmp_path: Path) -> None:
    cal = load_calibration(write_doc(tmp_path / "c.json", seed=7))
    assert cal.sigma_on_m == pytest.approx(math.sqrt(2.0))
    assert [b.excess_var_m2 for b in cal.bins] == pytest.approx([0.0, 0.4375])
    # K = 1.5 m: σ²_ALC = 0.5625 + 0.4375 = 1, w = 2 / 3; K = 0.8 m: 0.16, w = 2 / 2.16
    assert w_alc_calibrated(1.5, cal) == pytest.approx(2 / 3)
    assert w_alc_calibrated(0.8, cal) == pytest.approx(2 / 2.16)
    assert cal.document["provenance"]["seed"] == 7


def test_bins_with_too_few_decisions_leave_nothing_to_use(tmp_path: Path) -> None:
    with pytest.raises(AlconError, match="unusable calibration table"):
        load_calibration(write_doc(tmp_path / "c.json", table_of()))  # 1 and 3 decisions per bin


def test_an_edited_value_breaks_the_hash(tmp_path: Path) -> None:
    doc = json.loads(write_doc(tmp_path / "c.json").read_text())
    doc["table"]["bins"][1]["excess_var_m2"] = -5.0
    (tmp_path / "t.json").write_text(json.dumps(doc))
    with pytest.raises(AlconError, match="checksum mismatch"):
        load_calibration(tmp_path / "t.json")


def test_other_weights_are_refused(tmp_path: Path) -> None:
    table = forty_each()
    path = write_calibration(tmp_path / "c.json", calibration_document(table, {"models": {**models(), "alc": {"sha256": "ab" * 32}}}))
    with pytest.raises(AlconError, match="other alc weights"):
        load_calibration(path)
    assert load_calibration(path, check_models=False).sigma_on_m == pytest.approx(math.sqrt(2.0))


@pytest.mark.parametrize("damage", ["missing", "edited", "not json", "other format"])
def test_a_bad_calibration_falls_back_to_linear_with_one_warning(tmp_path: Path, damage: str) -> None:
    path = tmp_path / "calibration.json"
    if damage != "missing":
        write_doc(path)
    if damage == "edited":
        path.write_text(path.read_text().replace('"sigma_on_m": 1.4142', '"sigma_on_m": 9.4142'))
    elif damage == "not json":
        path.write_text(path.read_text()[:-20])
    elif damage == "other format":
        doc = json.loads(path.read_text())
        path.write_text(json.dumps({**doc, "format": "alcon.weights/1"}))
    config = FusionConfig(k_max_m=6.0, calibration_path=str(path))
    with pytest.warns(CalibrationWarning, match="alcon uses the linear w_ALC rule instead") as caught:
        first = resolve_fusion(config)
        second = resolve_fusion(config)
    assert len(caught) == 1 and str(path) in str(caught[0].message)
    for resolved in (first, second):
        assert resolved.fallback and resolved.calibration is None and resolved.config.rule == "linear"
        assert resolved.w_alc(3.0) == pytest.approx(0.5)  # linear: 1 − 3/6
    assert first.status is not None and first.status.problem is not None


def test_a_good_calibration_is_used_without_warning(tmp_path: Path) -> None:
    config = FusionConfig(calibration_path=str(write_doc(tmp_path / "c.json")))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resolved = resolve_fusion(config)
    assert not resolved.fallback and resolved.config.rule == "inverse-variance"
    assert resolved.w_alc(1.5) == pytest.approx(2 / 3)
    status = calibration_or_fallback(config.calibration_path)
    assert status.problem is None and status.calibration is not None and status.calibration.sha256 == resolved.calibration.sha256


def test_rules_without_calibration_read_none(tmp_path: Path) -> None:
    missing = str(tmp_path / "none.json")
    configs = (FusionConfig(rule="linear", calibration_path=missing),
               FusionConfig(sigma_on_m=1.0, sigma_alc_m=0.0, calibration_path=missing))
    for config in configs:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            resolved = resolve_fusion(config)
        assert resolved.status is None and not resolved.fallback


def test_the_benchmark_records_the_calibration_and_its_fallback(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from alcon.eval.benchmark import calibration_info
    from alcon.learning import calibration as module

    shipped = calibration_info(("rf", "alcon", "alcon:linear"))
    assert shipped["used_by"] == ["alcon"] and not shipped["fallback"] and shipped["sha256"] == load_calibration().sha256
    monkeypatch.setattr(module, "_shipped", lambda: tmp_path / "gone.json")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet = calibration_info(("rf", "nf"))  # nobody reads it: no warning
    assert quiet["used_by"] == [] and not quiet["fallback"] and quiet["sha256"] is None
    with pytest.warns(CalibrationWarning) as caught:
        info = calibration_info(("alcon", "alcon:inverse-variance"))
    assert len(caught) == 1
    assert info["fallback"] and info["sha256"] is None and "not found" in str(info["problem"])


@pytest.mark.slow
def test_alcon_calibrate_writes_a_checked_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    from alcon.cli import main

    out = tmp_path / "cal.json"
    assert main(["calibrate", "--episodes", "3", "--homes", "2", "--first-home", "2000000", "--seed", "5", "--backend", "serial",
                 "--out", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    prov, table = doc["provenance"], doc["table"]
    assert prov["workspaces"] == {"first": "procedural:2000000", "count": 2} and prov["episodes"] == 3 and prov["seed"] == 5
    assert prov["driver"] == "alcon:linear" and prov["models"] == models()
    assert sum(b["n_on"] for b in table["bins"]) == table["n_on"] <= table["decisions"]  # every K of U[0.5, 6] is in a bin
    assert table["decisions"] > 0 and table["episodes"] <= 3
    assert [(b["lo_m"], b["hi_m"]) for b in table["bins"]] == [(0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 6.0)]
    text = capsys.readouterr().out
    assert f"sha256 {doc['sha256']}" in text and "| 4–6 |" in text
    # three episodes leave every bin under 30 decisions: the file is honest but unusable
    assert "alcon cannot use it (unusable calibration table" in text
    with pytest.raises(AlconError, match="unusable"):
        load_calibration(out)


def test_alcon_calibrate_refuses_the_benchmark_homes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from alcon.cli import main

    assert main(["calibrate", "--first-home", "3", "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert "benchmark's procedural homes" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "c.json").exists()
