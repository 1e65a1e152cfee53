"""Camera: shapes, the pinhole model against rendered pixels, occlusion above l0, noise."""
import numpy as np
import pytest

from cartpole_sim.plant.camera import Camera, CameraConfig
from cartpole_sim.plant.physics import CartpoleWorld
from cartpole_sim.nodes.sim_node import camera_info_msg
from cartpole_sim.plant.urdf import PIVOT_HEIGHT_M, POLE_RADIUS_M

BACKGROUND_RGB = 255  # TinyRenderer clears to white


def render(fixation, state=(0.0, 0.0, 0.0, 0.0), config=CameraConfig()):
    world = CartpoleWorld(fixation_m=fixation)
    world.reset(state)
    rgb, depth = Camera(config, seed=0).render(world.client)
    world.close()
    return rgb, depth


def test_shapes_and_encodings():
    rgb, depth = render(1.0)
    assert rgb.shape == (120, 100, 3) and rgb.dtype == np.uint8
    assert depth.shape == (120, 100) and depth.dtype == np.float32
    assert np.isposinf(depth).any() and np.isfinite(depth).any()


def test_d415_intrinsics_and_camera_info():
    c = CameraConfig()
    assert c.hfov_deg == pytest.approx(69.4)
    # 160 px across 69.4 deg, then the central 100 columns
    assert c.fx == pytest.approx(80 / np.tan(np.radians(34.7)))
    info = camera_info_msg(c)
    assert (info.width, info.height) == (100, 120)
    K = np.array(info.k).reshape(3, 3)
    assert K == pytest.approx(c.K)
    assert np.array(info.p).reshape(3, 4)[:, :3] == pytest.approx(K)


@pytest.mark.parametrize("h,height", [(0.0, 0.5), (0.4, 0.8), (-0.5, 0.3)])
def test_projection_lands_on_the_rendered_pole(h, height):
    """A point on the pole's front surface projects (through K) onto a pixel of that depth."""
    _, depth = render(1.0, (h, 0.0, 0.0, 0.0))
    c = CameraConfig()
    u, v, d = c.project([h - POLE_RADIUS_M, 0.0, PIVOT_HEIGHT_M + height])
    assert depth[int(round(v)), int(round(u))] == pytest.approx(d, abs=2e-3)
    # image depth measures z: fixation depth = depth - camera distance (+ pole radius)
    assert depth[int(round(v)), int(round(u))] - c.distance_m + POLE_RADIUS_M == pytest.approx(h, abs=2e-3)


@pytest.mark.parametrize("l0,theta", [(0.5, 0.0), (0.7, 0.2), (0.3, -0.2)])
def test_pole_above_fixation_is_invisible(l0, theta):
    c = CameraConfig()
    state = (0.1, 0.0, theta, 0.0)
    rgb, depth = render(l0, state)
    rgb_full, depth_full = render(1.0, state)

    def pixel(s):  # pixel of the pole's axis at distance s along the pole
        x = state[0] + s * np.sin(theta)
        u, v, _ = c.project([x, 0.0, PIVOT_HEIGHT_M + s * np.cos(theta)])
        return int(round(v)), int(round(u))

    hidden = [pixel(s) for s in np.linspace(l0 + 0.03, 0.98, 20)]
    visible = [pixel(s) for s in np.linspace(0.03, l0 - 0.03, 10)]
    # the full pole is drawn at the hidden pixels (so the check below is not vacuous) ...
    assert all(np.isfinite(depth_full[p]) for p in hidden)
    # ... and at fixation l0 nothing is: background in depth and in RGB
    assert all(np.isposinf(depth[p]) for p in hidden)
    assert all((rgb[p] == BACKGROUND_RGB).all() for p in hidden)
    # the part below l0 is there, at the full pole's depth (to within tessellation, 1 mm)
    assert all(abs(depth[p] - depth_full[p]) < 1e-3 for p in visible)
    assert all((rgb[p] != BACKGROUND_RGB).any() for p in visible)
    # above the fixation point (2 px margin for the pole's width) no pixel shows anything,
    # where the full pole is drawn
    v_l0, _ = pixel(l0)
    above = slice(0, v_l0 - 2)
    assert np.isposinf(depth[above]).all() and (rgb[above] == BACKGROUND_RGB).all()
    assert np.isfinite(depth_full[above]).any()
    # below it the image is the full pole's, but for silhouette pixels re-rasterized a few mm off
    below = slice(v_l0 + 2, None)
    assert np.array_equal(np.isfinite(depth[below]), np.isfinite(depth_full[below]))
    fin = np.isfinite(depth[below])
    assert np.abs(depth[below][fin] - depth_full[below][fin]).max() < 5e-3


def test_noise_is_off_by_default_and_on_when_asked():
    a, da = render(1.0)
    b, db = render(1.0)
    assert (a == b).all() and np.array_equal(da, db)
    n, dn = render(1.0, config=CameraConfig(depth_noise_std_m=0.01, rgb_noise_std=5.0))
    finite = np.isfinite(da)
    assert np.std(dn[finite] - da[finite]) == pytest.approx(0.01, rel=0.2)
    assert np.abs(n.astype(int) - a).mean() > 1.0
    assert np.array_equal(np.isfinite(dn), finite)  # noise never invents or removes returns
