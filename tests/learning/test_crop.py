"""crop.py: the one preprocessing of training and inference."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.learning.crop import CropTransform, crop_box, input_crop, preprocess


def _exact(t: CropTransform, src: np.ndarray) -> np.ndarray:
    """Reference: explicit area weights (overlap of each output box with each cell)."""
    n = t.size
    w = max(t.side / n, 1.0)

    def weights(edge0: float, ncell: int) -> np.ndarray:
        m = np.zeros((n, ncell))
        for i in range(n):
            c = edge0 + (i + 0.5) * t.side / n
            lo, hi = c - w / 2, c + w / 2
            for k in range(ncell):
                m[i, k] = max(0.0, min(hi, k + 1) - max(lo, k)) / w
        return m

    return weights(t.row0, src.shape[0]) @ src.astype(float) @ weights(t.col0, src.shape[1]).T / 255.0


def test_round_trip_within_one_cell() -> None:
    rng = np.random.default_rng(0)
    mask = np.zeros((300, 200), bool)
    mask[40:180, 20:190] = True
    t = crop_box(mask)
    cells = rng.uniform(-50, 350, size=(200, 2))
    back = t.crop_to_cell(t.cell_to_crop(cells))
    assert np.abs(back - cells).max() < 1e-9
    # through the network's quantised view: a pixel centre maps back within one cell
    uv = t.cell_to_crop(cells)
    pix = (np.floor(uv * t.size) + 0.5) / t.size
    assert np.all(np.abs(t.crop_to_cell(pix) - cells) <= max(t.side / t.size, 1.0))


def test_crop_box_is_square_padded_and_centred() -> None:
    mask = np.zeros((400, 400), bool)
    mask[100:150, 50:250] = True  # 5 m x 20 m
    t = crop_box(mask, pad_m=3.0, resolution_m=0.1)
    assert t.side == pytest.approx(200 + 60)
    assert t.side_m == pytest.approx(26.0)
    assert t.metres_per_pixel == pytest.approx(26.0 / 240)
    # the bbox centre is the crop centre
    u, v = t.cell_to_crop([(100 + 149) / 2, (50 + 249) / 2])
    assert (u, v) == pytest.approx((0.5, 0.5))
    # long side: bbox edges [50, 250) padded by 30 cells; short side centred
    assert (t.col0, t.row0) == pytest.approx((20.0, 125.0 - 130.0))


def test_empty_mask_falls_back_to_whole_grid() -> None:
    t = crop_box(np.zeros((100, 60), bool))
    assert t.side == pytest.approx(100 + 60)


@pytest.mark.parametrize("window", [(-15.0, 20.0, 430.0), (-30.5, 40.2, 120.0), (10.0, 10.0, 240.0), (500.0, 0.0, 50.0)])
def test_apply_matches_exact_area_resampling(window: tuple[float, float, float]) -> None:
    rng = np.random.default_rng(1)
    src = rng.integers(0, 256, size=(160, 180)).astype(np.uint8)
    t = CropTransform(*window, size=48)
    out = t.apply(src)
    assert out.dtype == np.float32 and out.shape == (48, 48)
    np.testing.assert_allclose(out, _exact(t, src), atol=2e-6)


def test_outside_grid_reads_zero_and_values_scale_to_unit() -> None:
    src = np.full((50, 50), 255, np.uint8)
    t = CropTransform(-50.0, -50.0, 150.0, size=30)  # grid in the middle third
    out = t.apply(src)
    assert out.max() == pytest.approx(1.0)
    assert out[0, 0] == 0.0 and out[-1, -1] == 0.0
    assert out[15, 15] == pytest.approx(1.0)


def test_input_crop_includes_scores_outside_the_mapped_region() -> None:
    scores = np.zeros((300, 300), np.uint8)
    scores[250:260, 250:260] = 255
    mapped = np.zeros((300, 300), bool)
    mapped[10:50, 10:50] = True
    t = input_crop(scores, mapped)
    uv = t.cell_to_crop([[255, 255], [10, 10]])
    assert np.all((uv > 0) & (uv < 1))
    x, t2 = preprocess(scores, mapped)
    assert t2 == t and x.shape == (240, 240) and x.max() > 0.9
