"""synthetic.py: ground truth and augmentation of the training maps."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.learning.synthetic import (
    Augment,
    alc_score_map,
    augment,
    default_free_masks,
    make_dataset,
    on_score_map,
)
from alcon.world.generator import generate_home


def _room(h: int = 150, w: int = 120) -> np.ndarray:
    free = np.zeros((h, w), bool)
    free[30:-30, 30:-30] = True
    return free


def _l_shape() -> np.ndarray:
    free = np.zeros((200, 200), bool)
    free[30:170, 30:80] = True
    free[120:170, 30:170] = True
    return free


def _centroid(mask: np.ndarray) -> np.ndarray:
    return np.argwhere(mask).mean(axis=0)


@pytest.mark.parametrize("free", [_room(), _l_shape()])
def test_on_ground_truth_is_the_top_disk_centre(free: np.ndarray) -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        score, target = on_score_map(free, rng)
        assert score.dtype == np.uint8 and score.shape == free.shape
        r, c = (int(v) for v in target)
        assert (r, c) == tuple(target) and free[r, c]
        assert score[r, c] == 255
        np.testing.assert_allclose(_centroid(score == 255), target, atol=1e-9)
        assert set(np.unique(score)) <= {0, 50, 150, 255}
        assert np.count_nonzero(score == 255) == pytest.approx(np.pi * 20**2, rel=0.03)


def test_alc_ground_truth_is_the_disk_centre_within_k_of_free_space() -> None:
    free = _room(300, 300)
    rng = np.random.default_rng(1)
    free_cells = np.argwhere(free)
    for _ in range(20):
        score, rpg = alc_score_map(free, rng, (0.5, 6.0))
        assert set(np.unique(score)) == {0, 255}
        np.testing.assert_allclose(_centroid(score == 255), rpg, atol=0.15)
        d_m = np.sqrt(((free_cells - rpg) ** 2).sum(axis=1)).min() * 0.1
        assert d_m <= 6.0


def test_augmentation_keeps_the_target_on_the_top_disk() -> None:
    free = np.pad(_l_shape(), 60)
    rng = np.random.default_rng(2)
    aug = Augment(noise_prob=1.0)
    for _ in range(30):
        score, target = on_score_map(free, rng, radius_jitter=aug.radius_jitter, value_jitter=aug.value_jitter)
        s = augment(score, free, target, rng, aug)
        assert s.score_map.shape[0] * s.score_map.shape[1] == free.size
        top = s.score_map >= 200  # top disk ≥ 235 before noise; the others ≤ 170
        np.testing.assert_allclose(_centroid(top), s.target_cell, atol=1.5)
        assert s.mapped_mask.sum() == free.sum()


def test_flips_and_rotations_move_the_target_with_the_map() -> None:
    score = np.zeros((40, 60), np.uint8)
    score[7, 11] = 255
    rng = np.random.default_rng(3)
    aug = Augment(translate_m=0.0, noise_prob=0.0, drop_frac=0.0)
    for _ in range(40):
        s = augment(score, score > 0, np.array([7.0, 11.0]), rng, aug)
        r, c = (int(round(v)) for v in s.target_cell)
        assert s.score_map[r, c] == 255


@pytest.mark.parametrize("kind", ["on", "alc"])
def test_make_dataset_targets_sit_on_the_top_disk(kind: str) -> None:
    masks = [_room(), _l_shape(), generate_home(4).grid.cells == 0]
    X, y, transforms = make_dataset(masks, 40, kind, np.random.default_rng(5))  # type: ignore[arg-type]
    assert X.shape == (40, 1, 240, 240) and X.dtype == np.float32 and y.shape == (40, 2)
    assert X.min() >= 0.0 and X.max() <= 1.0
    assert np.all((y > 0.05) & (y < 0.95))
    assert len(transforms) == 40
    pix = np.clip((y * 240).astype(int), 1, 238)
    near = np.stack([X[np.arange(40), 0, pix[:, 1] + dr, pix[:, 0] + dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    assert np.all(np.median(near, axis=0) > 0.75)  # dropped pixels may hit the centre itself
    X2, y2, _ = make_dataset(masks, 40, kind, np.random.default_rng(5))  # type: ignore[arg-type]
    np.testing.assert_array_equal(X, X2)
    np.testing.assert_array_equal(y, y2)


def test_default_free_masks() -> None:
    masks = default_free_masks(0, 2)
    assert len(masks) == 2 and all(m.dtype == bool and m.any() for m in masks)
    again = default_free_masks(0, 1, first=1)
    np.testing.assert_array_equal(masks[1], again[0])




def test_training_disks_are_drawn_as_inference_draws_them() -> None:
    # r = 0.3 m at 0.1 m cells is 0.3 / 0.1 = 2.9999999999999996 cells in floating point, so the
    # cells exactly 3 cells from the centre (5, 5) sit on the rim: r**2 = 8.999999999999998 < 9.
    # score_map.draw_disk, the function the planners' score maps are drawn with, keeps all four
    # (its 1e-9 tolerance, in the test and the bounding box); a test against r**2 alone dropped them.
    free = np.zeros((11, 11), bool)
    free[5, 5] = True
    score, rpg = alc_score_map(free, np.random.default_rng(0), (0.0, 0.0), radius_m=0.3)
    assert rpg.tolist() == [5.0, 5.0]  # K = 0: the RPG is the one free cell
    on, _ = on_score_map(free, np.random.default_rng(0), radius_m=0.3)  # all three disks on the one cell
    d2 = {(r, c): (r - 5) ** 2 + (c - 5) ** 2 for r in range(11) for c in range(11)}
    for drawn in (score == 255, on == 255):
        cells = {(int(r), int(c)) for r, c in np.argwhere(drawn)}
        assert {(2, 5), (8, 5), (5, 2), (5, 8)} <= cells  # on the rim
        assert {rc for rc, v in d2.items() if v < 9} <= cells  # the 25 cells inside
        assert all(d2[rc] <= 9 for rc in cells)  # nothing beyond
    assert (score[score != 255] == 0).all() and (on[on != 255] == 0).all()
