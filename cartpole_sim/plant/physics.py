"""PyBullet cartpole world: the paper's cartpole (model.py) integrated in fine sub-steps.

Units and limits: state [h, h', theta, theta'] in (m, m/s, rad, rad/s); the force u on the cart
[N] is clamped to +-params.force_limit_n and held constant over each control period of
params.control_period_s seconds (0.02 s, 50 Hz), inside which PyBullet integrates
``substeps`` equal sub-steps (default 20, 1 ms each); with params.force_duty < 1 it acts on
the first round(force_duty * substeps) of them only (0.2: the paper's code's actuator). No joint damping, no link damping, no
joint friction, no default motors: the only forces are gravity and u.
"""
from __future__ import annotations

import os
import tempfile

import numpy as np
import pybullet as p

from cartpole_sim.plant.model import CartpoleParams, check_fixation
from cartpole_sim.plant.urdf import cartpole_urdf

CART_JOINT, POLE_JOINT = 0, 1


class CartpoleWorld:
    """One PyBullet client (DIRECT, headless) holding one cartpole."""

    def __init__(self, params: CartpoleParams = CartpoleParams(), fixation_m: float = 1.0,
                 substeps: int = 20) -> None:
        self.params = params
        self.fixation_m = check_fixation(fixation_m, params)
        if int(substeps) < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.force_substeps = max(1, round(params.force_duty * self.substeps))
        self.client = p.connect(p.DIRECT)
        self._build()

    def _build(self) -> None:
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -self.params.gravity_m_s2, physicsClientId=c)
        # One stepSimulation call advances one control period in `substeps` fixed sub-steps.
        p.setPhysicsEngineParameter(fixedTimeStep=self.params.control_period_s / self.substeps,
                                    numSubSteps=1, physicsClientId=c)
        self._dt_substep = self.params.control_period_s / self.substeps
        with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
            f.write(cartpole_urdf(self.params, self.fixation_m))
            path = f.name
        try:
            self.body = p.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                                   physicsClientId=c)
        finally:
            os.unlink(path)
        for link in (-1, CART_JOINT, POLE_JOINT):
            p.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0,
                             jointDamping=0.0, physicsClientId=c)
        for joint in (CART_JOINT, POLE_JOINT):
            # Bullet attaches a velocity motor to every joint by default; force=0 removes it.
            p.setJointMotorControl2(self.body, joint, p.VELOCITY_CONTROL, force=0.0,
                                    physicsClientId=c)

    def reset(self, state) -> np.ndarray:
        """Place the cartpole at state [h, h', theta, theta']."""
        h, hd, th, thd = (float(v) for v in state)
        p.resetJointState(self.body, CART_JOINT, h, hd, physicsClientId=self.client)
        p.resetJointState(self.body, POLE_JOINT, th, thd, physicsClientId=self.client)
        return self.state()

    def state(self) -> np.ndarray:
        (h, hd, *_), (th, thd, *_) = p.getJointStates(self.body, (CART_JOINT, POLE_JOINT),
                                                      physicsClientId=self.client)
        return np.array([h, hd, th, thd])

    def clamp_force(self, force_n: float) -> float:
        limit = self.params.force_limit_n
        return float(min(max(force_n, -limit), limit))

    def step(self, force_n: float) -> np.ndarray:
        """Hold force_n (clamped to the actuator limit) for one control period (its first
        force_duty share); return the state."""
        u = self.clamp_force(force_n)
        for k in range(self.substeps):
            p.setJointMotorControl2(self.body, CART_JOINT, p.TORQUE_CONTROL, force=u if k < self.force_substeps else 0.0,
                                    physicsClientId=self.client)
            p.stepSimulation(physicsClientId=self.client)
        return self.state()

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __del__(self) -> None:  # pragma: no cover - interpreter shutdown order varies
        try:
            self.close()
        except Exception:
            pass
