"""Test-time views of a grasp network: the angle maps must be turned back with the image."""

import numpy as np

from graspkit.grasp.inference import turn_back_angle
from graspkit.nn.views import view_average


def _orientation_net(x: np.ndarray) -> dict[str, np.ndarray]:
    """A stand-in for the network that is exactly rotation-equivariant: it reads each pixel's
    gradient direction of channel 0 as the grasp angle θ = atan2(-dy, dx) (image y runs down) and
    returns quality, cos 2θ, sin 2θ and width maps as the real heads do."""
    gy, gx = np.gradient(x[:, 0].astype(np.float64), axis=(1, 2))
    n2 = gx ** 2 + gy ** 2 + 1e-12
    cos2, sin2 = (gx ** 2 - gy ** 2) / n2, 2 * gx * (-gy) / n2
    quality = np.sqrt(n2)
    return {k: v[:, None].astype(np.float32) for k, v in
            {"quality": quality, "cos": cos2, "sin": sin2, "width": x[:, 1]}.items()}


def test_views_of_an_equivariant_net_give_back_its_angles():
    rng = np.random.default_rng(0)
    x = rng.random((2, 2, 24, 24)).astype(np.float32)
    x[:, 0] += np.linspace(0, 3, 24)[None, :] + 0.5 * np.linspace(0, 1, 24)[:, None]  # a dominant direction
    single = _orientation_net(x)
    for views in (4, 8):
        avg = view_average(_orientation_net, x, views, fix=turn_back_angle)
        for name in ("quality", "cos", "sin", "width"):
            np.testing.assert_allclose(avg[name], single[name], atol=1e-5, err_msg=f"{name}, {views} views")
    # without the angle fix the turned views disagree and their angle vectors partly cancel
    wrong = view_average(_orientation_net, x, 4)
    assert np.abs(wrong["cos"] - single["cos"]).max() > 0.5


def test_turn_back_angle_by_hand():
    m = np.full((1, 1, 2, 2), 0.6)
    assert turn_back_angle("cos", m, 1, False)[0, 0, 0, 0] == -0.6   # θ + 90°: cos 2θ flips
    assert turn_back_angle("sin", m, 2, False)[0, 0, 0, 0] == 0.6    # θ + 180°: unchanged
    assert turn_back_angle("sin", m, 0, True)[0, 0, 0, 0] == -0.6    # mirror: -θ
    assert turn_back_angle("cos", m, 0, True)[0, 0, 0, 0] == 0.6
    assert turn_back_angle("quality", m, 3, True)[0, 0, 0, 0] == 0.6
