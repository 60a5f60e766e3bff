"""The simulated scene of the paper's study: a switch, nine transceivers, nine cables, a gripper.

:func:`make_scene` draws the layout from the seed (:mod:`.layout`), builds the MuJoCo model
(:mod:`.build`), compiles and settles it. :class:`Scene` resets, moves the gripper, reports
cable points and goals, renders (:mod:`.render`) and checks the outcome (:mod:`.outcome`).
The protocol: ``docs/design.md`` and paper.txt section IV-B.
"""

from __future__ import annotations

import numbers

import mujoco
import numpy as np

from ..grasp_goals import GoalRule, grasp_goals
from ..start_pose import StartRule, choose_start, gripper_box
from ..switch import port_hinge
from .build import PARK_POSITION, CableBuild, build_spec
from .config import SceneConfig
from .geometry import check_path, check_point, resample_polyline
from .layout import Layout, parametric_tab_pose, sample_layout, tab_keypoints
from .outcome import Outcome, SceneEvaluation
from .pulltab import pulltab_keypoints, transform_points
from .render import RIG_CAMERA_NAMES, SceneRendering
from .reseat_mechanics import ReseatMechanics
from .rest_shape import straighten_rest_shape

__all__ = ["Outcome", "RIG_CAMERA_NAMES", "Scene", "make_scene", "tab_keypoints"]

_MIN_SETTLE_TIME = 0.2  # s; settling never stops earlier (slow chain modes)
_SETTLE_CHECK_EVERY = 10  # steps between settle-velocity checks


class Scene(SceneRendering, SceneEvaluation, ReseatMechanics):
    """A built, settled scene plus the gripper interface the benchmark drives.

    Create it with :func:`make_scene`. Cables are indexed like ``occupied_ports``.

    Attributes
    ----------
    seed : int
    config : SceneConfig
    model : mujoco.MjModel
    data : mujoco.MjData
    target_port : int
        Top-row column of the target transceiver.
    occupied_ports : list of int
        Populated top-row columns, ascending.
    target_cable : int
        Index of the target's cable.
    keypoints : (n_cables, 5, 3) array
        k1..k5 of every pull tab: :func:`tab_keypoints` for the box tabs (lower surface),
        :func:`tabgrasp.sim.pulltab.pulltab_keypoints` placed by the hinge pose for
        parametric tabs (mid-surface).
    tab_params : tuple of PullTabParams or None
        The parametric tabs, indexed like the cables; None for the box tabs.
    tab_poses : (n_cables, 4, 4) array or None
        T_world_tab of each parametric tab (its hinge frame); None for the box tabs.
    pp, pf, p0 : (3,) arrays
        Pre-grasp goal k5 - (0, 0, pregrasp_drop) under the boot's ceiling; final grasp
        (midpoint of k1, k2 in x, y, with z = pp.z), both by
        :func:`tabgrasp.grasp_goals.grasp_goals` on the true key points; start, chosen
        from the settled true cables by :func:`tabgrasp.start_pose.choose_start`
        (:meth:`set_start` replaces it with the robot's own choice).
    p0_is_free : bool
        Whether the scene's own p0 was found free of cables (not updated by
        :meth:`set_start`).
    crop_center, crop_size : (3,) arrays
        The planner's crop box (centre pp + crop_center_offset).
    gripper_size : (3,) array
        Full box extents (width x, length y, height z).
    bundle_centers : (2, 3) array
        Left and right bundle cylinder centres (axis along x).
    cable_ends : (n_cables, 3) array
        Bundle points the cable ends are held at.
    settle_steps : int
        Steps the settling took.
    cable_slack_requested : (n_cables,) array
        Slack fraction each cable was asked for (``config.cable_slack`` under
        'paper-replication', drawn from ``config.cable_slack_range`` under 'faithful').
    cable_slack : (n_cables,) array
        Realised slack fraction: chain length from the boot's end to the held point over the
        routing spline's chord length, minus 1 (exactly the requested under 'faithful'; the
        rounding to whole capsules adds to it under 'paper-replication').
    cable_slack_m : (n_cables,) array
        Realised slack in metres (chain length minus routing length).
    """

    def __init__(
        self,
        seed: int,
        config: SceneConfig,
        layout: Layout,
        model: mujoco.MjModel,
        builds: list[CableBuild],
    ) -> None:
        self.seed = seed
        self.config = config
        #: called with the scene after every step of a motion (e.g. a
        #: :class:`tabgrasp.sim.video.TrialVideo`); None: nothing
        self.step_observer = None
        self.model = model
        self.data = mujoco.MjData(model)
        self.target_port = layout.target_port
        self.occupied_ports = list(layout.occupied_ports)
        self.target_cable = self.occupied_ports.index(layout.target_port)
        self.bundle_centers = layout.bundle_centers.copy()
        self.cable_ends = layout.cable_ends.copy()
        self._cable_sides = np.asarray(layout.cable_side)
        self.gripper_size = np.array(config.gripper_size, dtype=float)
        self.tab_params = layout.tab_params
        if layout.tab_params is None:
            self.tab_poses = None
            self.keypoints = np.array(
                [
                    tab_keypoints(config.column_x(c), config, d)
                    for c, d in zip(self.occupied_ports, layout.tab_droop)
                ]
            )
        else:
            self.tab_poses = np.array(
                [
                    parametric_tab_pose(config.column_x(c), config, d)
                    for c, d in zip(self.occupied_ports, layout.tab_droop)
                ]
            )
            self.keypoints = np.array(
                [
                    transform_points(pose, pulltab_keypoints(tab))
                    for pose, tab in zip(self.tab_poses, layout.tab_params)
                ]
            )
        self._index_model(builds)
        self._compute_goals()
        self.settle_steps = self._settle()
        self._settled_state = self._get_state()
        self._settled_points = [p.copy() for p in self.cable_points()]
        self._settled_bend_radius = self._bend_radii()
        self.p0, self.p0_is_free = choose_start(
            self.pp,
            self.crop_center,
            self.crop_size,
            self.cable_points(),
            StartRule.from_config(config),
        )
        self.reset()

    # ------------------------------------------------------------------ indexing
    def _index_model(self, builds: list[CableBuild]) -> None:
        model = self.model
        self._boot_points = [b.boot_points for b in builds]
        self._cable_bodies = [np.array([model.body(n).id for n in b.body_names]) for b in builds]
        self._grips = np.array([b.grip for b in builds])
        self._last_bodies = np.array([bodies[-1] for bodies in self._cable_bodies])
        self._hold_eqs = np.array([model.equality(b.hold_name).id for b in builds])
        # every tie's slide qpos address ('faithful'; empty otherwise)
        self._tie_slide_qpos = np.array(
            [model.joint(b.tie_joints[0]).qposadr[0] for b in builds if b.tie_joints], dtype=int
        )
        self._tie_dofs = np.array(
            [model.joint(name).dofadr[0] for b in builds for name in b.tie_joints], dtype=int
        )
        nominal = np.array([b.nominal_length for b in builds])
        length = np.array([b.length for b in builds])
        self.cable_slack_requested = np.array([b.slack_requested for b in builds])
        self.cable_slack_m = length - nominal
        self.cable_slack = length / nominal - 1.0
        # consecutive capsule pairs of every cable (the boot first), for the bend radii
        first, second, owner = [], [], []
        for index, bodies in enumerate(self._cable_bodies):
            chain = [model.body(f"cable{index}_boot").id, *bodies]
            first += chain[:-1]
            second += chain[1:]
            owner += [index] * (len(chain) - 1)
        self._bend_pairs = (np.array(first), np.array(second))
        self._bend_owner = np.array(owner)
        # bend radius at a joint: mean length of its two capsules / the angle between them
        capsule = {
            model.body(f"cable{i}_boot").id: self.config.cable_segment_length
            for i in range(len(builds))
        }
        for bodies, grip in zip(self._cable_bodies, self._grips):
            capsule.update({int(b): self.config.cable_segment_length for b in bodies})
            capsule[int(bodies[-1])] = grip
        self._bend_lengths = np.array(
            [0.5 * (capsule[int(a)] + capsule[int(b)]) for a, b in zip(first, second)]
        )
        self._bend_starts = np.flatnonzero(np.r_[True, np.diff(self._bend_owner) != 0])
        self._cable_centers = self.bundle_centers[(self._cable_sides > 0).astype(int)]
        self._gripper_body = model.body("gripper").id
        self._gripper_geom = model.geom("gripper_box").id
        self._gripper_qpos = np.array([model.joint(f"gripper_{a}").qposadr[0] for a in "xyz"])
        self._gripper_qvel = np.array([model.joint(f"gripper_{a}").dofadr[0] for a in "xyz"])
        self._gripper_ctrl = np.array([model.actuator(f"gripper_servo_{a}").id for a in "xyz"])
        # geom id -> cable index (-1 for geoms that are not part of a cable)
        self._geom_cable = np.full(model.ngeom, -1, dtype=int)
        # geom id -> transceiver index of a pull tab piece (-1 otherwise)
        self._geom_tab = np.full(model.ngeom, -1, dtype=int)
        for geom_id in range(model.ngeom):
            name = model.geom(geom_id).name
            for prefix, table in (("cable", self._geom_cable), ("tab", self._geom_tab)):
                if name.startswith(prefix) and "_" in name:
                    table[geom_id] = int(name[len(prefix) : name.index("_")])
        self._index_reseat()
        not_cable = [self._gripper_qvel, self._tie_dofs, self._module_dofs, self._jaw_dofs]
        self._cable_dofs = np.setdiff1d(np.arange(model.nv), np.concatenate(not_cable))

    def _compute_goals(self) -> None:
        config = self.config
        k = self.keypoints[self.target_cable]
        hinge = port_hinge(self, self.target_port)  # the switch model at its true pose
        self.pp, self.pf = grasp_goals(k, GoalRule.from_config(config), hinge)
        self.crop_size = np.array(config.crop_size, dtype=float)
        self.crop_center = self.pp + np.array(config.crop_center_offset, dtype=float)

    # ------------------------------------------------------------------ state
    _STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION

    def _get_state(self) -> np.ndarray:
        state = np.empty(mujoco.mj_stateSize(self.model, self._STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, state, self._STATE_SPEC)
        return state

    def _reset_statistics(self) -> None:
        self._steps = 0
        self._peak_force = 0.0
        self._min_gripper_contact_dist = np.inf
        self._unstable = False
        n = self.n_cables
        self._max_tie_tension = np.zeros(n)
        self._max_cable_force = np.zeros(n)
        self._max_servo_force = 0.0
        self._min_bend_radius = np.full(n, np.inf)
        self._max_tie_offset = 0.0
        self._max_tie_slide = 0.0
        self._tie_end_inside = True
        self._reset_reseat()
        self._record_harm()  # the state the run starts from counts too

    def _settle(self) -> int:
        """Run gravity settling with the gripper parked; returns the steps taken."""
        self._teleport_gripper(PARK_POSITION)
        model, data = self.model, self.data
        max_steps = int(np.ceil(self.config.settle_time / model.opt.timestep))
        min_steps = int(np.ceil(_MIN_SETTLE_TIME / model.opt.timestep))
        for step in range(1, max_steps + 1):
            mujoco.mj_step(model, data)
            if step >= min_steps and step % _SETTLE_CHECK_EVERY == 0:
                speed = np.abs(data.qvel[self._cable_dofs]).max(initial=0.0)
                if speed < self.config.settle_velocity_tol:
                    break
        data.time = 0.0
        return step

    def reset(self) -> None:
        """Restore the settled state and put the gripper (at rest) at p0."""
        mujoco.mj_setState(self.model, self.data, self._settled_state, self._STATE_SPEC)
        # mj_setState keeps the warning counters; a warning of an earlier run must not make
        # this one look unstable.
        self.data.warning.number[:] = 0
        self.data.warning.lastinfo[:] = 0
        self._teleport_gripper(self.p0)
        self._reset_statistics()

    def _teleport_gripper(self, tip: np.ndarray) -> None:
        self.data.qpos[self._gripper_qpos] = tip
        self.data.qvel[self._gripper_qvel] = 0.0
        self.data.ctrl[self._gripper_ctrl] = tip
        mujoco.mj_forward(self.model, self.data)

    def place_gripper(self, tip: np.ndarray) -> None:
        """Teleport the gripper tip (no physics step; cables stay where they are).

        For tests and for constructing states for :meth:`evaluate`.

        Parameters
        ----------
        tip : (3,) array
        """
        self._teleport_gripper(check_point(tip, "tip"))

    # ------------------------------------------------------------------ queries
    @property
    def n_cables(self) -> int:
        return len(self.occupied_ports)

    @property
    def target_tip(self) -> np.ndarray:
        """(3,) the target tab's true tip k5, m (what the loop aims the scan at)."""
        return self.keypoints[self.target_cable, 4]

    @property
    def gripper_tip(self) -> np.ndarray:
        """(3,) current simulated tip position."""
        return self.data.qpos[self._gripper_qpos].copy()

    def cable_points(self) -> list[np.ndarray]:
        """Current joint positions of every cable chain, both ends included.

        Returns
        -------
        list of (M_i, 3) arrays
            Module front, boot joints, every ball joint, and the held end, 1 cm apart (the
            last step shorter under 'faithful': the exact slack ends in a partial capsule).
        """
        xpos, xmat = self.data.xpos, self.data.xmat
        result = []
        for boot, bodies, grip in zip(self._boot_points, self._cable_bodies, self._grips):
            last = bodies[-1]
            end = xpos[last] + grip * xmat[last].reshape(3, 3)[:, 0]
            result.append(np.vstack([boot, xpos[bodies], end]))
        return result

    def held_points(self) -> np.ndarray:
        """(n_cables, 3) current held point of every cable (its end at the tie)."""
        last = self._last_bodies
        axes = self.data.xmat[last][:, [0, 3, 6]]
        return self.data.xpos[last] + self._grips[:, None] * axes

    def gripper_box(self, tip: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Corners (min, max), each (3,), of the gripper box with its tip at ``tip``."""
        return gripper_box(self.gripper_tip if tip is None else tip, self.gripper_size)

    # ------------------------------------------------------------------ start pose
    def set_start(self, p0: np.ndarray) -> None:
        """Park the gripper at ``p0`` (3,), m, from the next :meth:`reset` on: the start the
        robot chose from what it perceived (:func:`tabgrasp.start_pose.choose_start`)
        instead of the one chosen from the true cables.

        Raises
        ------
        ValueError
            If ``p0`` is not a finite (3,) point.
        """
        self.p0 = check_point(p0, "p0")

    # ------------------------------------------------------------------ motion
    def move_gripper(self, path: np.ndarray, hold_time: float | None = None) -> None:
        """Drive the tip along a polyline at ``config.gripper_speed``, physics running.

        The servo target starts at the current target (p0 after :meth:`reset`), goes to
        ``path[0]`` and then along the path, resampled by arc length (one sample per
        step), then holds the last point for ``config.hold_time``. Contact statistics
        accumulate until the next :meth:`reset`, so the method can be called repeatedly.

        Parameters
        ----------
        path : (T, 3) array
            Tip positions, T >= 1, finite; total length <= ``config.max_path_length``.
        hold_time : float, optional
            Rest at the end, s (default ``config.hold_time``).
        """
        path = check_path(path)
        polyline = np.vstack([self.data.ctrl[self._gripper_ctrl], path])
        keep = np.concatenate([[True], np.linalg.norm(np.diff(polyline, axis=0), axis=1) > 0])
        polyline = polyline[keep]
        length = float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
        if length > self.config.max_path_length:
            raise ValueError(
                f"path length {length:.3f} m exceeds "
                f"config.max_path_length = {self.config.max_path_length} m"
            )
        step = self.config.gripper_speed * self.model.opt.timestep
        targets = resample_polyline(polyline, step)[1:]
        hold_time = self.config.hold_time if hold_time is None else float(hold_time)
        if not np.isfinite(hold_time) or hold_time < 0.0:
            raise ValueError(f"hold_time must be finite and >= 0, got {hold_time!r}")
        hold = int(np.ceil(hold_time / self.model.opt.timestep))
        for target in targets:
            self._step_towards(target)
        for _ in range(hold):
            self._step_towards(polyline[-1])

    def _step_towards(self, target: np.ndarray) -> None:
        self.data.ctrl[self._gripper_ctrl] = target
        self._mj_step()
        self._steps += 1
        self._record_contacts()
        self._record_harm()
        if self.step_observer is not None:
            self.step_observer(self)

    def _record_contacts(self) -> None:
        """Update peak gripper-obstacle force and deepest gripper contact of this step."""
        data = self.data
        if data.ncon == 0:
            return
        contact = data.contact
        geoms = contact.geom
        with_gripper = (geoms == self._gripper_geom).any(axis=1)
        if not with_gripper.any():
            return
        others = geoms[with_gripper].sum(axis=1) - self._gripper_geom
        cable = self._geom_cable[others]
        dist = contact.dist[with_gripper]
        self._min_gripper_contact_dist = min(self._min_gripper_contact_dist, float(dist.min()))
        obstacle = (cable >= 0) & (cable != self.target_cable)
        address = contact.efc_address[with_gripper][obstacle]
        address = address[address >= 0]
        if address.size:
            # Pyramidal cone, condim 3: the normal force is the sum of the 4 facet forces.
            rows = address[:, None] + np.arange(4)
            force = float(data.efc_force[rows].sum())
            self._peak_force = max(self._peak_force, force)

    def execute(self, trajectory: np.ndarray) -> Outcome:
        """reset(), move_gripper(trajectory), evaluate()."""
        trajectory = check_path(trajectory)
        self.reset()
        self.move_gripper(trajectory)
        return self.evaluate()


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if int(seed) < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


def make_scene(seed: int, config: SceneConfig | None = None) -> Scene:
    """Build, compile and settle a random scene.

    Parameters
    ----------
    seed : int
        Non-negative; the same seed and config give a bit-identical model and settled state.
    config : SceneConfig, optional
        Defaults to ``SceneConfig()``.

    Returns
    -------
    Scene
        Settled, with the gripper at rest at p0.
    """
    seed = _check_seed(seed)
    if config is None:
        config = SceneConfig()
    elif not isinstance(config, SceneConfig):
        raise ValueError(f"config must be a SceneConfig, got {type(config).__name__}")
    layout = sample_layout(seed, config)
    spec, builds = build_spec(layout, config)
    model = spec.compile()
    if config.rest_shape == "straight":
        straighten_rest_shape(model, [build.body_names for build in builds])
    return Scene(seed, config, layout, model, builds)
