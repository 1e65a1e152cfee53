"""URDF of the cartpole, generated from CartpoleParams and the fixation height.

Links: ``track`` (fixed, visual only), ``cart`` on a prismatic joint along world x, and ``pole``
on a revolute joint about world y whose positive angle tips the pole towards +x. The pole's
inertial block carries the model's mass, centre of mass and inertia; PyBullet honours it only
when the file is loaded with ``URDF_USE_INERTIA_FROM_FILE`` (physics.py does). No link has a
collision shape, so nothing can derive an inertia from geometry, and nothing collides.

Only the part of the pole below the fixation height l0 has a visual: the rest is invisible to
the camera in depth and in RGB while its mass stays where the model puts it.
"""
from __future__ import annotations

from cartpole_sim.plant.model import CartpoleParams

CART_SIZE_M = (0.30, 0.30, 0.15)  # x, y, z of the cart's box
PIVOT_HEIGHT_M = 0.20  # hinge height above the track (top of the cart)
POLE_RADIUS_M = 0.025  # visual radius of the pole
TRACK_HALF_LENGTH_M = 1.2

# RGBA colours, chosen so RGB frames separate cart, pole and background.
TRACK_RGBA = "0 0.8 0.8 1"
CART_RGBA = "0.2 0.2 0.8 1"
POLE_RGBA = "0.9 0.5 0.1 1"

# PyBullet needs a strictly positive inertia; this is 1e-7 of the point mass's m l^2.
_TINY_INERTIA = 1e-8


def _link(name: str, mass_kg: float, com_z_m: float | None, inertia_kgm2: tuple[float, float, float],
          visual_z_m: float, geometry: str, rgba: str) -> str:
    """One <link>: its inertial block (centre of mass at com_z_m on the link's z axis; None: no
    origin element) and its one visual."""
    ixx, iyy, izz = inertia_kgm2
    origin = "" if com_z_m is None else f'\n      <origin xyz="0 0 {com_z_m}"/>'
    return f"""  <link name="{name}">
    <inertial>{origin}
      <mass value="{mass_kg}"/>
      <inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 {visual_z_m}"/>
      <geometry>{geometry}</geometry>
      <material name="{name}"><color rgba="{rgba}"/></material>
    </visual>
  </link>
"""


def cartpole_urdf(params: CartpoleParams, fixation_m: float) -> str:
    """URDF text for the cartpole with the pole visible up to fixation_m metres."""
    i_perp = max(params.pole_inertia_com_kgm2, _TINY_INERTIA)
    cx, cy, cz = CART_SIZE_M
    l0 = fixation_m
    track = _link("track", 0, None, (0, 0, 0), 0.01, f'<box size="{2 * TRACK_HALF_LENGTH_M} 0.05 0.02"/>',
                  TRACK_RGBA)
    cart = _link("cart", params.cart_mass_kg, 0, (_TINY_INERTIA,) * 3, PIVOT_HEIGHT_M - cz / 2,
                 f'<box size="{cx} {cy} {cz}"/>', CART_RGBA)
    pole = _link("pole", params.pole_mass_kg, params.pole_com_m, (i_perp, i_perp, _TINY_INERTIA), l0 / 2,
                 f'<cylinder radius="{POLE_RADIUS_M}" length="{l0}"/>', POLE_RGBA)
    return f"""<?xml version="1.0"?>
<robot name="cartpole">
{track}{cart}  <joint name="cart_slider" type="prismatic">
    <parent link="track"/>
    <child link="cart"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-100" upper="100" effort="1e9" velocity="1e9"/>
    <dynamics damping="0" friction="0"/>
  </joint>
{pole}  <joint name="pole_hinge" type="continuous">
    <parent link="cart"/>
    <child link="pole"/>
    <origin xyz="0 0 {PIVOT_HEIGHT_M}"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
</robot>
"""
