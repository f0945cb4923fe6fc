"""Build the MuJoCo world for a scenario: `models/uav.xml` plus the scenario's cylinders (via MjSpec).

This is the one place in Python that knows MJCF names; everything else uses the ids resolved here.

The fixed wing (`uav.model = "fixed_wing"`, docs/fixed_wing.md) is the same MJCF restructured before compiling
(`fixed_wing_xml`): the airframe (its inertia, visual geoms and cubemap cameras) moves into a child body `airframe`
on a roll hinge, the servo site stays in the level heading frame `uav`, the `yaw_accel` actuator becomes the
integrator of the autopilot's turn-rate command, and two velocity servos are added (`roll_rate`, `yaw_rate`). The
unicycle's model is untouched.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco.wrapper import MjModel as DmMjModel

from uav_mj.fixed_wing import GRAVITY, Autopilot  # noqa: F401 (GRAVITY: re-exported)
from uav_mj.fixed_wing import turn_rate_limit as coordinated_turn_rate
from uav_mj.scenario import Scenario

MODEL_PATH = Path(__file__).resolve().parents[1] / "models" / "uav.xml"

UAV_BODY = "uav"
JOINTS = ("x", "y", "yaw")
AIRSPEED, SIDESLIP, YAW = "airspeed", "sideslip", "yaw_accel"
OBSTACLE_HEIGHT_M = 200.0  # cylinders stand on z = 0; the UAV flies at its body's z (50 m)
OBSTACLE_RGBA = (0.85, 0.25, 0.2, 1.0)
# The fixed wing's extra names (fixed_wing_xml), and the stiffness of its servos: kv = SERVO_RATE x inertia, like the
# translational servos' 1e4 x mass, so each settles in 1e-4 s.
AIRFRAME, ROLL, ROLL_RATE, YAW_RATE = "airframe", "roll", "roll_rate", "yaw_rate"
SERVO_RATE = 1.0e4  # 1/s
NOMINAL_INERTIA = 1.0e-6  # kg m^2 (heading frame) and kg (airframe): MuJoCo needs mass and inertia on moving bodies


def obstacle_geom_name(name: str) -> str:
    return f"obstacle/{name}"  # prefixed so an obstacle can never clash with the vehicle's geoms


@dataclass(frozen=True)
class StateLayout:
    """Where the vehicle sits in the model's arrays, resolved once by `build`."""

    qpos_adr: np.ndarray  # (3,) x, y, yaw
    dof_adr: np.ndarray  # (3,) x_dot, y_dot, yaw_rate
    airspeed: int  # actuator ids
    sideslip: int
    yaw: int  # psi_ddot in (the unicycle's yaw torque; the fixed wing's turn-rate integrator)
    # The fixed wing (-1 for the unicycle): the roll joint's qpos and dof, the two servos, the turn-rate command's act.
    roll_qpos: int = -1
    roll_dof: int = -1
    roll_rate: int = -1
    yaw_rate: int = -1
    turn_command: int = -1

    @property
    def fixed_wing(self) -> bool:
        return self.roll_qpos >= 0

    def bank(self, qpos: np.ndarray) -> np.ndarray:
        """(M,) rad: the bank phi of each lane (positive: left wing down, into a counter-clockwise turn)."""
        return qpos[:, self.roll_qpos]

    def roll_rate_of(self, qvel: np.ndarray) -> np.ndarray:
        return qvel[:, self.roll_dof]

    def turn_rate_command(self, act: np.ndarray) -> np.ndarray:
        """(M,) rad/s: the autopilot's turn-rate command psi_dot_d (the integrator's activation)."""
        return act[:, self.turn_command]


@dataclass(frozen=True)
class World:
    """A compiled model and everything the episode needs to index it."""

    model: mujoco.MjModel
    qpos_adr: np.ndarray  # (3,) qpos addresses of x, y, yaw
    dof_adr: np.ndarray  # (3,) qvel addresses of x, y, yaw
    actuator_airspeed: int
    actuator_sideslip: int
    actuator_yaw: int
    obstacle_geoms: np.ndarray  # (N,) geom ids, scenario order
    obstacle_xy: np.ndarray  # (N, 2) m, at t = 0 (moving ones: geometry.positions_at)
    obstacle_radius: np.ndarray  # (N,) m, true
    obstacle_assumed_radius: np.ndarray  # (N,) m, size priors given to laws
    obstacle_names: tuple[str, ...]
    obstacle_velocity: np.ndarray  # (N, 2) m/s, constant (0 for standing ones)
    obstacle_mocap: np.ndarray  # (N,) mocap ids of the moving obstacles' bodies, -1 for standing ones
    max_turn_rate: float | None = None  # rad/s, the unicycle's coordinated-turn clamp g tan(bank_max) / airspeed
    fixed_wing: dict | None = None  # the fixed wing's StateLayout fields (roll_qpos, ...); None for the unicycle
    autopilot: Autopilot | None = None  # the fixed wing's inner-loop constants (one lane)

    @property
    def moving(self) -> bool:
        return bool((self.obstacle_mocap >= 0).any())

    @property
    def layout(self) -> StateLayout:
        return StateLayout(
            self.qpos_adr,
            self.dof_adr,
            self.actuator_airspeed,
            self.actuator_sideslip,
            self.actuator_yaw,
            **(self.fixed_wing or {}),
        )

    def physics(self) -> UavPhysics:
        """A fresh dm_control Physics on this model (each environment owns one)."""
        physics = UavPhysics.from_model(DmMjModel(self.model))
        if self.max_turn_rate is not None:
            physics.turn_limit = (
                int(self.dof_adr[2]),
                self.max_turn_rate,
                float(self.model.actuator_ctrlrange[self.actuator_yaw, 1]) * self.model.opt.timestep,
            )
        if self.autopilot is not None:
            physics.autopilot = (self.layout, self.autopilot)
        return physics


def may_reach_turn_limit(
    turn_rate: np.ndarray | float, limit: np.ndarray | float, max_change: np.ndarray | float, nstep: int
) -> bool:
    """Whether any |psi_dot| could pass its limit within nstep physics steps (each changes it by <= max_change)."""
    return bool((np.abs(turn_rate) + max_change * nstep > limit).any())


def clamp_turn_rate(turn_rate: np.ndarray | float, limit: np.ndarray | float) -> np.ndarray:
    """The coordinated-turn limit: |psi_dot| <= limit (NaN passes, for MuJoCo's checks to report)."""
    return np.where(np.abs(turn_rate) > limit, np.copysign(limit, turn_rate), turn_rate)


def autopilot_step(
    layout: StateLayout, autopilot: Autopilot, qpos: np.ndarray, act: np.ndarray, ctrl: np.ndarray
) -> None:
    """Set the fixed wing's two servo targets for the next physics step from the state now (uav_mj.fixed_wing):
    (M, ...) rows of the lanes; ctrl is written in place. Called before every physics step, by both fronts."""
    roll_rate, yaw_rate = autopilot.controls(layout.turn_rate_command(act), layout.bank(qpos))
    ctrl[:, layout.roll_rate] = roll_rate
    ctrl[:, layout.yaw_rate] = yaw_rate


class UavPhysics(dm_mujoco.Physics):
    # (yaw dof, max |psi_dot| in rad/s, max |psi_ddot| x timestep: the most psi_dot can change in one physics step)
    turn_limit: tuple[int, float, float] | None = None
    autopilot: tuple[StateLayout, Autopilot] | None = None  # the fixed wing's inner loop (world.autopilot_step)

    def step(self, nstep: int = 1) -> None:
        if self.autopilot is not None:
            self._step_fixed_wing(nstep)
            return
        if self.turn_limit is None:
            super().step(nstep)
            return
        dof, limit, max_change = self.turn_limit
        d = self.data.ptr
        if not may_reach_turn_limit(d.qvel[dof], limit, max_change, nstep):
            super().step(nstep)  # cannot reach the limit in these steps: no per-step check needed
            return
        # The bank angle saturates: the turn rate cannot exceed its limit at any physics step (not only at control
        # steps). The clamp sits between MuJoCo's two half-steps, so the next step's velocity-dependent quantities
        # (mj_step1) are computed from the clamped rate, as after any other step (uav_mj.batch clamps between
        # whole mj_steps, which is the same sequence).
        m = self.model.ptr
        with self.check_invalid_state():
            for _ in range(nstep):
                if self.legacy_step:  # dm_control's convention: mj_step1 has already run for this state
                    mujoco.mj_step2(m, d)
                else:
                    mujoco.mj_step(m, d)
                d.qvel[dof] = clamp_turn_rate(d.qvel[dof], limit)
                if self.legacy_step:
                    mujoco.mj_step1(m, d)

    def _step_fixed_wing(self, nstep: int) -> None:
        """The inner loop runs between physics steps, as the autopilot of a real aircraft runs at its own loop rate:
        before every step the servo targets are set from the state (uav_mj.batch sets them before every mj_step of
        its lanes, the same sequence)."""
        assert self.autopilot is not None  # step() calls this for a fixed wing only
        layout, autopilot = self.autopilot
        m, d = self.model.ptr, self.data.ptr
        qpos, act, ctrl = d.qpos[None], d.act[None], d.ctrl[None]
        with self.check_invalid_state():
            for _ in range(nstep):
                autopilot_step(layout, autopilot, qpos, act, ctrl)
                if self.legacy_step:  # mj_step1 has already run for this state (it does not read ctrl)
                    mujoco.mj_step2(m, d)
                    mujoco.mj_step1(m, d)
                else:
                    mujoco.mj_step(m, d)

    def after_reset(self) -> None:
        # dm_control's default runs mj_forward with actuation disabled, which leaves the servos' actuator velocity
        # at 0: the first (legacy) step would then see 0 m/s and fly its first substep at ~2x airspeed. The task
        # sets meaningful controls in initialize_episode, so a plain forward is right here.
        self.forward()


def dynamics_key(scenario: Scenario) -> tuple:
    """What of a scenario `build` puts into the model's structure or its shared options (obstacles are
    visual-only; the actuator limit and the lag's time constant are per-simulation fields of a batch).

    Scenarios with equal keys step bit-identically on one compiled model with those per-simulation fields, which is
    how `uav_mj.batch` runs many episodes on one `mujoco.batch.Batch`. Whoever makes `build` read another scenario
    field into the model adds it here (or sets it per simulation in the batch).
    """
    a = scenario.actuator
    return (scenario.sim.timestep_s, a.lag_s > 0.0, a.delay_s, scenario.uav.model)


def turn_rate_limit(scenario: Scenario) -> float:
    """rad/s: the coordinated-turn limit g tan(bank_max) / airspeed, inf without a bank limit (the unicycle's
    actuator.max_bank_deg, or the fixed wing's uav.max_bank_deg)."""
    bank = scenario.bank_limit_deg
    return math.inf if bank is None else coordinated_turn_rate(bank, scenario.uav.speed)


def _find(parent: ET.Element, path: str) -> ET.Element:
    """The element at `path` under `parent`, which the model file has."""
    found = parent.find(path)
    assert found is not None, f"the model has no {path}"
    return found


def fixed_wing_xml(path: Path = MODEL_PATH) -> str:
    """The MJCF of `uav.xml` restructured for the fixed wing (see the module docstring; models/README.md)."""
    root = ET.parse(path).getroot()
    uav = _find(root, f".//body[@name='{UAV_BODY}']")
    inertial = _find(uav, "inertial")
    diaginertia = inertial.get("diaginertia")
    assert diaginertia is not None, "the model's UAV inertial has no diaginertia"
    airframe = ET.Element("body", name=AIRFRAME)
    # Positive roll = left wing down: the bank into a counter-clockwise (psi_dot > 0) turn, the heading's sense.
    ET.SubElement(airframe, "joint", name=ROLL, type="hinge", axis="-1 0 0")
    ET.SubElement(
        airframe,
        "inertial",
        pos=inertial.get("pos", "0 0 0"),
        quat=inertial.get("quat", "1 0 0 0"),
        mass=repr(NOMINAL_INERTIA),
        diaginertia=diaginertia,
    )
    inertial.set("diaginertia", " ".join([repr(NOMINAL_INERTIA)] * 3))  # the heading frame keeps the mass only
    for child in list(uav):
        if child.tag in ("geom", "camera"):  # the airframe's shape and its cameras roll with it
            uav.remove(child)
            airframe.append(child)
    uav.append(airframe)
    actuators = _find(root, "actuator")
    yaw = _find(actuators, f"general[@name='{YAW}']")
    yaw.set("dyntype", "integrator")  # act = psi_dot_d = integral of the commanded psi_ddot; no force of its own
    yaw.set("gainprm", "0")
    yaw.set("actlimited", "true")
    ET.SubElement(actuators, "velocity", name=ROLL_RATE, joint=ROLL, kv="1")
    ET.SubElement(actuators, "velocity", name=YAW_RATE, joint=JOINTS[2], kv="1")
    return ET.tostring(root, encoding="unicode")


def _velocity_servo(model: mujoco.MjModel, actuator: str, kv: float) -> None:
    a = model.actuator(actuator)
    a.gainprm[0], a.biasprm[2] = kv, -kv


def build(scenario: Scenario) -> World:
    fixed_wing = scenario.uav.fixed_wing
    spec = mujoco.MjSpec.from_string(fixed_wing_xml()) if fixed_wing else mujoco.MjSpec.from_file(str(MODEL_PATH))
    spec.option.timestep = scenario.sim.timestep_s
    if scenario.sensor.rendered:  # the rendered camera draws its cubemap faces side by side in one offscreen buffer
        g, c = spec.visual.global_, scenario.sensor
        g.offwidth, g.offheight = max(g.offwidth, c.faces * c.resolution), max(g.offheight, c.resolution)
    names = scenario.obstacle_names
    for o, name in zip(scenario.obstacles, names):
        # A moving cylinder stands on a mocap body, which the task moves every control step (MuJoCo's way of
        # scripting a body's pose), so the model's state (and a rendered image) shows where it is.
        parent, z = spec.worldbody, OBSTACLE_HEIGHT_M / 2
        if o.moving:
            parent = spec.worldbody.add_body(
                name=obstacle_geom_name(name), mocap=True, pos=[o.position[0], o.position[1], 0.0]
            )
        parent.add_geom(
            name=obstacle_geom_name(name),
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[o.radius, OBSTACLE_HEIGHT_M / 2, 0.0],
            pos=[0.0, 0.0, z] if o.moving else [o.position[0], o.position[1], z],
            rgba=OBSTACLE_RGBA,
            contype=0,
            conaffinity=0,
        )
    limit = scenario.actuator.max_yaw_accel
    yaw = spec.actuator(YAW)
    yaw.ctrlrange = [-limit, limit]
    a = scenario.actuator
    # The exact first-order lag of the achieved yaw acceleration, at any timestep (filterexact; MuJoCo's
    # forward-Euler 'filter' diverges for dt > 2 tau).
    if a.lag_s > 0.0:
        yaw.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
        yaw.dynprm = [a.lag_s] + [0.0] * 9
    if a.delay_s > 0.0:  # pure transport delay: a ring buffer of past controls in the physics state
        # MuJoCo looks the sample up by time; accumulated float time puts t - delay a hair before a sample now and
        # then, which would hold the previous control one step longer. Half a step less lands between samples.
        yaw.delay = a.delay_s - 0.5 * scenario.sim.timestep_s
        yaw.nsample = round(a.delay_s / scenario.sim.timestep_s) + 2
    if fixed_wing:  # the turn-rate command saturates at the bank limit's rate (the autopilot's anti-windup)
        yaw.actrange = [-turn_rate_limit(scenario), turn_rate_limit(scenario)]
    model = spec.compile()

    uav = model.body(UAV_BODY).id
    yaw_dof = model.joint("yaw").dofadr[0]
    extra, autopilot = None, None
    if fixed_wing:
        airframe, roll_dof = model.body(AIRFRAME).id, model.joint(ROLL).dofadr[0]
        _velocity_servo(model, ROLL_RATE, SERVO_RATE * (model.body_inertia[airframe, 0] + model.dof_armature[roll_dof]))
        _velocity_servo(
            model,
            YAW_RATE,
            SERVO_RATE * (model.body_inertia[airframe, 2] + model.body_inertia[uav, 2] + model.dof_armature[yaw_dof]),
        )
        extra = dict(
            roll_qpos=int(model.joint(ROLL).qposadr[0]),
            roll_dof=int(roll_dof),
            roll_rate=model.actuator(ROLL_RATE).id,
            yaw_rate=model.actuator(YAW_RATE).id,
            turn_command=int(model.actuator_actadr[model.actuator(YAW).id]),
        )
        autopilot = Autopilot.of([scenario.uav], scenario.sim.timestep_s)
    else:
        # The yaw actuator's gain must equal the yaw inertia, so that ctrl is psi_ddot exactly (eq. 4).
        model.actuator(YAW).gainprm[0] = model.body_inertia[uav, 2] + model.dof_armature[yaw_dof]
    return World(
        model=model,
        qpos_adr=np.array([model.joint(j).qposadr[0] for j in JOINTS]),
        dof_adr=np.array([model.joint(j).dofadr[0] for j in JOINTS]),
        actuator_airspeed=model.actuator(AIRSPEED).id,
        actuator_sideslip=model.actuator(SIDESLIP).id,
        actuator_yaw=model.actuator(YAW).id,
        obstacle_geoms=np.array([model.geom(obstacle_geom_name(name)).id for name in names], dtype=int),
        obstacle_xy=np.array([o.position for o in scenario.obstacles], dtype=float).reshape(-1, 2),
        obstacle_radius=np.array([o.radius for o in scenario.obstacles], dtype=float),
        obstacle_assumed_radius=np.array([o.assumed_radius for o in scenario.obstacles], dtype=float),
        obstacle_names=names,
        obstacle_velocity=np.array([o.velocity for o in scenario.obstacles], dtype=float).reshape(-1, 2),
        obstacle_mocap=np.array(
            [
                model.body_mocapid[model.body(obstacle_geom_name(name)).id] if o.moving else -1
                for o, name in zip(scenario.obstacles, names)
            ],
            dtype=int,
        ),
        max_turn_rate=None if a.max_bank_deg is None else turn_rate_limit(scenario),
        fixed_wing=extra,
        autopilot=autopilot,
    )
