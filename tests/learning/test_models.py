"""models.py: shapes and the soft-argmax geometry."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from alcon.learning import models  # noqa: E402


def test_shapes_and_build_round_trip() -> None:
    x = torch.rand(3, 1, 240, 240)
    actor, critic = models.SoftArgmaxActor(), models.PooledCritic()
    assert actor(x).shape == (3, 2)
    assert critic(x).shape == (3,)
    assert isinstance(models.build(actor.architecture()), models.SoftArgmaxActor)
    assert isinstance(models.build(critic.architecture()), models.PooledCritic)
    with pytest.raises(ValueError):
        models.build({"name": "resnet", "version": 1})
    with pytest.raises(ValueError):
        models.build({"name": "softargmax", "version": 99})


def test_soft_argmax_of_a_peak_is_its_pixel_centre() -> None:
    heat = torch.full((1, 1, 60, 60), -1e4)
    heat[0, 0, 10, 45] = 0.0
    uv = models.soft_argmax(heat)[0, 0]
    assert uv.tolist() == pytest.approx([(45 + 0.5) / 60, (10 + 0.5) / 60])


@pytest.mark.parametrize("k1", [4, 8])
def test_feature_pixels_are_centred_on_the_crop_grid(k1: int) -> None:
    trunk = models.Trunk(1, 1, k1)
    assert trunk(torch.zeros(1, 1, 240, 240)).shape == (1, 1, 60, 60)
    conv = trunk.conv1
    # output pixel j covers input pixels 4j - pad .. 4j - pad + k - 1: centre 4j + 1.5
    pad, k = conv.padding[0], conv.kernel_size[0]
    assert -pad + (k - 1) / 2 == pytest.approx(1.5)


def test_untrained_actor_starts_at_the_crop_centre() -> None:
    torch.manual_seed(0)
    out = models.SoftArgmaxActor()(torch.zeros(1, 1, 240, 240))
    assert out[0].tolist() == pytest.approx([0.5, 0.5], abs=1e-3)
