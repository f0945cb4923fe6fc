"""The fixed wing's inner loop (its autopilot), written once over lanes: what turns a law's psi_ddot into a bank.

The laws command the yaw acceleration psi_ddot (controllers/, unchanged). A fixed wing cannot: it turns by banking,
psi_dot = g tan(phi) / V (a coordinated turn at airspeed V), and its roll answers a bank command with its own
dynamics. The inner loop, at every physics step (docs/fixed_wing.md):

    psi_dot_d = integral of psi_ddot_cmd dt, |psi_dot_d| <= g tan(phi_max) / V   the turn-rate command (anti-windup)
    phi_cmd   = atan(V psi_dot_d / g)                                           coordinated-turn bank, |.| <= phi_max
    p_cmd     = clip((phi_cmd - phi) (1 - e^(-dt/tau)) / dt, -p_max, p_max)     roll attitude loop -> roll-rate demand
    r_cmd     = g tan(phi) / V                                                  the turn the bank makes

- psi_dot_d is the activation of the model's `yaw_accel` actuator (MuJoCo dyntype="integrator", actlimited, actrange
  = +-g tan(phi_max)/V), so it lives in the physics state (reset, batched and replayed with it); its control is still
  the law's psi_ddot.
- p_cmd is the roll attitude loop of a fixed-wing autopilot (ArduPlane's AP_RollController: the demanded roll rate
  is the bank error over the time constant, limited to RLL2SRV_RMAX), here in its exact discrete form: over one
  physics step of a constant bank command the bank closes the fraction 1 - e^(-dt/tau) of its error, the step
  response of a first-order lag of time constant tau at the sample times, for any dt (tau = 0: the bank reaches its
  command in one step). It is the target of the `roll_rate` velocity servo on the roll joint (the rate loop, kv =
  1e4 x Ixx: it settles in ~1e-4 s, each step reaching 99 % of its target).
- r_cmd is the target of the `yaw_rate` velocity servo on the yaw joint (turn coordination): the heading turns at the
  rate the bank sustains, and the sideslip servo (zero velocity along the heading's lateral axis) then supplies the
  lateral force m V psi_dot = m g tan(phi), the horizontal component of the banked lift.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

GRAVITY = 9.80665  # m/s^2 (the model itself has no gravity: no vertical motion)


def turn_rate_limit(max_bank_deg: float, speed: float) -> float:
    """rad/s: the coordinated-turn rate at the bank limit, g tan(phi_max) / V."""
    return GRAVITY * math.tan(math.radians(max_bank_deg)) / speed


def attitude_gain(tau: float, dt: float) -> float:
    """1/s: the bank error closed per second by the exact discrete first-order lag, (1 - e^(-dt/tau)) / dt."""
    return (1.0 if tau == 0.0 else -math.expm1(-dt / tau)) / dt


def bank_command(turn_command: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """rad: the coordinated-turn bank for a turn-rate command, atan(V psi_dot_d / g)."""
    return np.arctan(speed * turn_command / GRAVITY)


@dataclass
class Autopilot:
    """Per-lane constants of the inner loop, (M,) arrays (the lanes of one model: fixed wings only)."""

    speed: np.ndarray  # m/s, airspeed V
    gain: np.ndarray  # 1/s, attitude_gain(tau, dt)
    max_roll_rate: np.ndarray  # rad/s, p_max

    @classmethod
    def of(cls, uavs: Sequence, timestep_s: float) -> Autopilot:
        """From the lanes' `Scenario.uav` (fixed wings), for a physics timestep."""
        return cls(
            speed=np.array([u.speed for u in uavs], dtype=float),
            gain=np.array([attitude_gain(u.roll_time_constant, timestep_s) for u in uavs], dtype=float),
            max_roll_rate=np.radians([u.roll_rate_limit_deg_s for u in uavs]).astype(float),
        )

    def take(self, rows) -> Autopilot:
        return Autopilot(self.speed[rows], self.gain[rows], self.max_roll_rate[rows])

    def controls(self, turn_command: np.ndarray, roll: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(roll-rate target p_cmd, yaw-rate target r_cmd) for the next physics step, from the turn-rate command
        psi_dot_d and the bank phi now. Elementwise, so a lane's values are the same alone or in a batch."""
        error = bank_command(turn_command, self.speed) - roll
        rate = np.minimum(np.maximum(error * self.gain, -self.max_roll_rate), self.max_roll_rate)
        return rate, GRAVITY * np.tan(roll) / self.speed


__all__ = ["GRAVITY", "Autopilot", "attitude_gain", "bank_command", "turn_rate_limit"]
