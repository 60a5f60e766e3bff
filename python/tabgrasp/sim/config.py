"""Scene configuration: every number of the paper's simulation protocol in one place.

All values are SI (metres, seconds, kilograms, newtons). The world frame is the one of
``docs/design.md``: x to the right along the port rows, y into the switch, z up; the
switch front panel is the plane y = 0 and its centre is the origin.

Sources quoted in the field docs:

* "paper"  - paper.txt section IV-B ("We first evaluate the method in 1000 random scenes").
* "table"  - the table of ``docs/design.md`` (vendor pages and estimates).
* "choice" - our own choice, with the reason given next to the field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .reseat_config import ReseatConfig

__all__ = ["PHYSICS_MODELS", "PHYSICS_REST_SHAPE", "REST_SHAPES", "SceneConfig"]

PHYSICS_MODELS = ("paper-replication", "faithful")
REST_SHAPES = ("routing", "straight")
#: Each physics model's own rest shape (``cable_rest_shape=None``; docs/decisions/0027).
PHYSICS_REST_SHAPE = {"paper-replication": "routing", "faithful": "straight"}


@dataclass(frozen=True)
class SceneConfig:
    """Geometry, physics and execution settings of one simulated switch scene.

    The dataclass is frozen; derive variants with ``dataclasses.replace(config, ...)``
    (or :meth:`replace`). Invalid values raise ``ValueError`` at construction.

    Attributes
    ----------
    n_rows, n_columns : int
        Port grid, 2 x 18 = 36 ports (paper). Only the top row is populated (paper).
    port_pitch_x : float
        Port pitch along x, 21 mm (table: 20.5-21.5 mm).
    row_spacing_z : float
        Distance between the row centres, 14 mm (table: 12-14 mm); the top row centre is at
        z = +row_spacing_z / 2, the bottom one at -row_spacing_z / 2.
    n_occupied : int
        Number of consecutive populated top-row ports containing the target, 9 (paper:
        "half of the row").
    module_width, module_height : float
        QSFP28 module cross-section, 18.35 x 8.5 mm (table).
    module_standout : float
        How far the module sticks out of the panel, 15 mm (table: 11-20 mm).
    tab_length, tab_width, tab_thickness : float
        Pull-tab loop measured from the module's top front edge: 35 mm long, 10 mm wide,
        1 mm thick (table: 30-45 mm, 8-12 mm, about 1 mm).
    tab_side_width : float
        Width of each side strip of the loop, 2 mm (choice: a loop, not a solid tab).
    tab_tip_length, tab_tip_width : float
        The tip bar closing the loop, 3 mm long and 6 mm wide (choice: a tapered tip so that
        k5 is a well defined point ahead of the corners k3, k4).
    tab_droop_deg_range : tuple of float
        Downward tilt of the tab, uniform in [1, 4] degrees per tab (choice: "slightly
        bent"; above about 4.5 degrees the tip of a 35 mm tab would cut into its own cable,
        whose top is 1 mm above the module centre).
    tab_model : str
        'boxes' (default): every tab is the four-box loop above (tab_length ... tab_tip_width),
        the model the published planning benchmark numbers were measured with.
        'parametric': every tab is drawn from the scene seed (its own stream, so ports,
        droops and cables stay those of the same seed with boxes) by
        :func:`tabgrasp.sim.pulltab.sample_pulltab_params` - loop or solid, 30-45 mm long,
        bent and twisted, in the tab palette - and drawn as a visual mesh with a chain of
        boxes for contacts (see sim/build.py); tab_length ... tab_tip_width are then unused.
    cable_segment_length, cable_radius : float
        Capsule length 1 cm (joint to joint) and radius 1 mm (paper).
    cable_boot_length : float
        Rigid connector boot at the module front, 2 cm, modelled as two fixed capsules
        (choice: LC/MPO boots are stiff and about this long).
    cable_mass_per_length : float
        4 g/m (table: 2.0 mm jacket, about 4 kg/km).
    cable_bending_stiffness : float
        EI = 1e-4 N m^2 (table: 3e-5 .. 5e-4; we take the geometric middle). Each ball joint
        gets the spring constant k = EI / segment_length (table).
    cable_damping_time : float
        Joint damping is ``k * cable_damping_time`` (choice, 20 ms, about twice the
        critical damping of a joint with the armature below: measured, 3-10 ms settle
        slower and ring longer after a push, and the cable is quasi-static at gripper
        speeds anyway).
    cable_joint_period_steps : float
        Every ball-joint dof gets the armature (added rotational inertia) that makes its
        spring period 2 pi sqrt(armature / k) this many time steps, 14 (choice: a 4e-5 kg
        capsule has a rotational inertia of about 1e-9 kg m^2, which with k = 0.01 N m/rad
        oscillates with a 2 ms period and is unstable at any usable
        step; armature slows the oscillation without changing any equilibrium shape, and
        the cable stays quasi-static anyway because its joints are overdamped). At the
        defaults this is 2e-7 kg m^2; below about 7 steps per period the chains explode.
    cable_rest_shape : str or None
        The cables' stress-free shape: 'routing' (the spline each cable is built along, so a
        pushed cable springs back to its routing) or 'straight' (a real cord's: every ball
        joint's spring reference is the straight chain, and the routing spline is only the
        initial pose, from which the cable settles between its boot and its tie;
        :mod:`tabgrasp.sim.rest_shape`). None (default): the physics model's own
        (:attr:`rest_shape`): 'routing' under 'paper-replication' (its records bit for bit),
        'straight' under 'faithful' (why: docs/decisions/0027).
    cable_slack : float
        Extra cable length relative to the spline's arc length, 2 % (choice: real cables
        are never taut); the capsule count is then rounded up to a whole number and the
        spline is reshaped so that the chain of whole 1 cm capsules ends at the bundle point.
    cable_friction : float
        Sliding friction of cable contacts, 0.5 (choice: PVC jacket on metal / PVC).
    bundle_radius : float
        Bundle (cable tie) cylinder radius 1.5 cm (paper).
    bundle_half_length : float
        Half length of the bundle cylinder along its axis, 5 mm (choice).
    bundle_center_y : float
        y of the bundle cylinder centres, -8 cm (choice: in front of the tabs, so cables run
        from the ports forwards and sideways to the switch edges; at -6 cm the edge-port
        cables would end closer than two capsules to their boot).
    bundle_height_offset : float
        Each bundle centre is at top-row height + uniform[-1, 1] cm, independently per side
        (paper). The bundle centres are at x = -/+ n_columns * port_pitch_x / 2 (paper: "left
        and right edge of the switch"); their axis is along x, the direction in which the
        cables run through a tie at the switch edge (choice, see sim/build.py).
    gripper_width, gripper_length, gripper_height : float
        Gripper bounding box, 10 x 30 x 6 mm (choice, brief).
    gripper_mass : float
        0.1 kg (choice), gravity compensated.
    gripper_kp : float
        Position-servo stiffness per axis, 4000 N/m (choice: cable forces are below 0.1 N,
        so the servo error is below 0.03 mm, and sqrt(kp / m) = 200 rad/s is stable at the
        2 ms step). Velocity gain is critical damping, handled implicitly.
    gripper_speed : float
        Tip speed along the commanded path, 5 cm/s (choice: a careful pushing speed).
    hold_time : float
        Time the gripper stands still at the end of each ``move_gripper`` call so the
        cables come to rest, 0.25 s (measured: after a push the cables still move a few
        mm in the first 50 ms, and about 0.2 mm per 50 ms after 0.25 s).
    pregrasp_drop : float
        p_p = k5 - (0, 0, pregrasp_drop), 12 mm (choice: the gripper top face then ends
        9 mm below k5, below the bottom of the target cable's exit at the module centre
        for every box tab), unless the ceiling below is lower (:mod:`tabgrasp.grasp_goals`).
    pregrasp_boot_clearance : float
        p_p is at most so high that the gripper's top face passes this far under the target
        cable's boot on the straight move to p_f, 1 mm (the reach tolerance: a tip up to
        1 mm above p_p still clears the boot, the servo's drift on the move aside). Only
        tabs that rise towards their tip meet the ceiling (parametric tabs, about a third
        of them).
    crop_size : tuple of float
        Planner crop box, 8 x 4 x 4 cm (paper), centred at p_p + crop_center_offset.
    crop_center_offset : tuple of float
        (0, -1.5 cm, +1 cm) (choice, brief: the crop reaches forwards and up from p_p).
    start_height : float
        p_0 is this far above p_p, 15 mm (choice, see ``Scene`` for the rule).
    start_clearance_x : float
        Cables closer than gripper_width / 2 + 3 mm in x count when placing p_0 (choice).
    timestep : float
        1 ms. 2 ms is stable too and 1.6x cheaper, but its stiffest safe gripper contact
        (4 ms) lets a pressed capsule sink more than a radius into the gripper in some
        scenes; 1 ms with a 2 ms contact keeps it well within (``docs/design.md``).
    bundle_hold_timeconst : float
        solref time constant of the equality that holds each cable's end at its bundle
        point, 20 ms: MuJoCo's default, which the paper's MuJoCo scenes presumably used (it
        does not say). On a chain this light that hold is soft: the ends settle within 1 mm,
        but a push drags them a median 6 mm and up to 2-3 cm (``Outcome.max_end_drift``),
        like a cable sliding through a loose tie. Stiffer holds (e.g. 5 ms) drag the ends
        less but lower the success rate (taut cables then stop the gripper short of p_p);
        whether real ties hold firmer is open (``docs/decisions/0004``).
    contact_timeconst : float
        solref time constant of the gripper's contacts, 2 ms = 2 steps (MuJoCo's stiffest
        recommended; its 20 ms default let pressed capsules sink > 1 radius).
    settle_time : float
        Longest settling time under gravity before planning, 0.6 s (choice; settling stops
        earlier once every cable joint moves slower than ``settle_velocity_tol``).
    settle_velocity_tol : float
        0.01 rad/s (choice: a 1 cm segment then moves < 0.1 mm/s; settling never stops
        before 0.2 s, after which the cables creep by well under a millimetre).
    solver : str
        Constraint solver, 'newton' (default), 'cg' or 'pgs' (CG was unstable in our
        pushing runs).
    solver_iterations, solver_ls_iterations : int
        Solver iteration caps, 20 and 10.
    cable_cable_contacts, cable_static_contacts : bool
        Whether cables collide with each other and with panel, modules and tabs (both on:
        affordable, ``docs/design.md``). Gripper-cable contacts are always on.
    max_path_length : float
        Longest path ``move_gripper`` accepts in one call, 0.5 m (bound on the loop).
    physics : str
        'paper-replication' (default) or 'faithful' (``docs/decisions/0019``).
        'paper-replication' is the model the published figures were measured with, kept bit
        for bit (:meth:`paper_replication`): each cable end held at its bundle point by a
        connect equality to the world at ``bundle_hold_timeconst`` (a soft spring), slack
        ``cable_slack`` plus the rounding to whole capsules. 'faithful' is a physical tie
        (sim/build.py): the end is held stiffly (``tie_hold_steps``) to a light tie body that
        slides along the tie axis above ``tie_slip_force`` within ``tie_slide_range`` and
        sideways within ``tie_play``; each cable's slack is drawn from ``cable_slack_range``
        and realised exactly. Harm and tie fields are measured under both; the failure
        classes ``blocked_by_force`` and ``harm`` are given under 'faithful' only (so the
        replication's outcomes stay those it was published with).
    cable_slack_range : tuple of float
        'faithful': each cable's slack (extra length over its routing spline, a fraction)
        uniform in [2 %, 8 %], from a random stream of its own (ports, droops and ends stay
        those of the same seed under 'paper-replication'). Estimate, not a measurement: a
        dressed rack routes each cord from its port to the side manager with a visible sag
        (not taut: a taut cord loads the connector latch; not looped: spare length is stored
        in the manager beyond the tie); a sag of 1-3 cm over the 10-25 cm run from port to
        tie is 2-8 %.
    tie_slip_force : float
        'faithful': force along the cable above which it slides through its tie, 1 N (the
        slide joint's ``frictionloss``). Estimate: a hook-and-loop tie cinched around a
        bundle of 2 mm cords presses each with a newton or two, friction 0.3-0.5 (PVC on
        PVC / nylon), so about 0.5-1 N per cord; no datasheet gives it. Under it the end
        holds (the test: a 0.3 N pull moves it < 0.5 mm).
    tie_slide_range : float
        'faithful': how far a cable can slide through its tie either way, 10 mm: the slack
        stored beyond the tie (estimate: cords in a bundle are loose enough between ties
        for about a centimetre). A joint limit (stiff, like the hold).
    tie_play : float
        'faithful': sideways play of the cable inside its tie, 1 mm either way on each of the
        two axes across the tie (a cinched tie leaves the cord little room). Ends drawn closer
        to the rim than sqrt(2) x the play are moved inwards to that distance (sim/layout.py):
        the band stops a cord at the rim, so the play never carries it out of the cylinder.
    tie_hold_steps : float
        'faithful': time constant of the end's hold to its tie, and of the tie's slide
        limits and friction, in time steps, 2 (MuJoCo's stiffest recommended; with
        impedance 0.99 a pull along the cable moves the end about 0.5 mm per newton at 1 ms,
        0.2 mm/N at 0.5 ms, measured: the hold's softness scales with the chain end's light
        effective mass). Tied to the step so the hold stiffens with a finer step.
    tie_mass : float
        'faithful': mass of a tie body, 1 g (choice: light against the gripper's 0.1 kg,
        heavy enough against the chain's end; gravity compensated, the tie is on the rack).
    cable_force_limit : float
        Harm: a cable pressed by more than this total force from one other object (the
        gripper, another cable, a module or tab) at any step, 5 N (estimate: fiber patch
        cords are specified for crush loads of hundreds of N/10 cm spread over a plate, but
        a 1 cm gripper edge concentrates the load; 5 N is the issue's conservative figure).
    cable_min_bend_radius : float
        Harm: the smallest allowed bend radius, 25 mm (TIA-568 quotes 25 mm for 2-4 fiber
        cords under no load, 50 mm under load; 20-40 mm is the usual range for 2 mm cords).
        Measured at every joint as segment length / angle between consecutive capsules.
    reseat : ReseatConfig or None
        None (default): today's scene, static modules and the plain gripper box, for the
        planning benchmark. A :class:`ReseatConfig`: the reseat task's scene
        (:mod:`tabgrasp.sim.reseat`): every module on a latched slide in its cage with its
        tab and cable boot, and a gripper with two force-limited jaws stowed inside the box;
        the gripper then collides with modules, tabs and the panel too.
    """

    # switch and ports (paper, table)
    n_rows: int = 2
    n_columns: int = 18
    port_pitch_x: float = 0.021
    row_spacing_z: float = 0.014
    n_occupied: int = 9
    # transceiver (table)
    module_width: float = 0.01835
    module_height: float = 0.0085
    module_standout: float = 0.015
    # pull tab (table, choice)
    tab_length: float = 0.035
    tab_width: float = 0.010
    tab_thickness: float = 0.001
    tab_side_width: float = 0.002
    tab_tip_length: float = 0.003
    tab_tip_width: float = 0.006
    tab_droop_deg_range: tuple[float, float] = (1.0, 4.0)
    tab_model: str = "boxes"
    # cable (paper, table)
    cable_segment_length: float = 0.01
    cable_radius: float = 0.001
    cable_boot_length: float = 0.02
    cable_mass_per_length: float = 0.004
    cable_bending_stiffness: float = 1e-4
    cable_damping_time: float = 0.02
    cable_joint_period_steps: float = 14.0
    cable_rest_shape: str | None = None
    cable_slack: float = 0.02
    cable_friction: float = 0.5
    # bundles (paper, choice)
    bundle_radius: float = 0.015
    bundle_half_length: float = 0.005
    bundle_center_y: float = -0.08
    bundle_height_offset: float = 0.01
    # gripper (choice)
    gripper_width: float = 0.010
    gripper_length: float = 0.030
    gripper_height: float = 0.006
    gripper_mass: float = 0.1
    gripper_kp: float = 4000.0
    gripper_speed: float = 0.05
    hold_time: float = 0.25
    # planning geometry (paper, choice)
    pregrasp_drop: float = 0.012
    pregrasp_boot_clearance: float = 0.001
    crop_size: tuple[float, float, float] = (0.08, 0.04, 0.04)
    crop_center_offset: tuple[float, float, float] = (0.0, -0.015, 0.01)
    start_height: float = 0.015
    start_clearance_x: float = 0.003
    # physics (see sim/build.py)
    timestep: float = 0.001
    contact_timeconst: float = 0.002
    bundle_hold_timeconst: float = 0.02
    settle_time: float = 0.6
    settle_velocity_tol: float = 0.01
    solver: str = "newton"
    solver_iterations: int = 20
    solver_ls_iterations: int = 10
    cable_cable_contacts: bool = True
    cable_static_contacts: bool = True
    max_path_length: float = 0.5
    # physics model (docs/decisions/0019)
    physics: str = "paper-replication"
    cable_slack_range: tuple[float, float] = (0.02, 0.08)
    tie_slip_force: float = 1.0
    tie_slide_range: float = 0.01
    tie_play: float = 0.001
    tie_hold_steps: float = 2.0
    tie_mass: float = 0.001
    # harm thresholds
    cable_force_limit: float = 5.0
    cable_min_bend_radius: float = 0.025
    reseat: ReseatConfig | None = None

    def __post_init__(self) -> None:
        self._check_integers()
        self._check_positive_floats()
        self._check_ranges()

    # ------------------------------------------------------------------ validation
    def _check_integers(self) -> None:
        for name in (
            "n_rows",
            "n_columns",
            "n_occupied",
            "solver_iterations",
            "solver_ls_iterations",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"SceneConfig.{name} must be a positive int, got {value!r}")
        if self.n_occupied > self.n_columns:
            raise ValueError(
                f"SceneConfig.n_occupied ({self.n_occupied}) exceeds n_columns ({self.n_columns})"
            )
        if self.solver not in ("newton", "cg", "pgs"):
            raise ValueError(
                f"SceneConfig.solver must be 'newton', 'cg' or 'pgs', got {self.solver!r}"
            )
        if self.physics not in PHYSICS_MODELS:
            raise ValueError(
                f"SceneConfig.physics must be one of {PHYSICS_MODELS}, got {self.physics!r}"
            )
        if self.cable_rest_shape is not None and self.cable_rest_shape not in REST_SHAPES:
            raise ValueError(
                f"SceneConfig.cable_rest_shape must be one of {REST_SHAPES}, "
                f"got {self.cable_rest_shape!r}"
            )
        if self.tab_model not in ("boxes", "parametric"):
            raise ValueError(
                f"SceneConfig.tab_model must be 'boxes' or 'parametric', got {self.tab_model!r}"
            )
        if self.reseat is not None and not isinstance(self.reseat, ReseatConfig):
            raise ValueError(
                f"SceneConfig.reseat must be a ReseatConfig or None, got {self.reseat!r}"
            )
        for name in ("cable_cable_contacts", "cable_static_contacts"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"SceneConfig.{name} must be a bool")

    def _check_positive_floats(self) -> None:
        positive = (
            "port_pitch_x",
            "row_spacing_z",
            "module_width",
            "module_height",
            "module_standout",
            "tab_length",
            "tab_width",
            "tab_thickness",
            "tab_side_width",
            "tab_tip_length",
            "tab_tip_width",
            "cable_segment_length",
            "cable_radius",
            "cable_boot_length",
            "cable_mass_per_length",
            "cable_bending_stiffness",
            "cable_damping_time",
            "cable_joint_period_steps",
            "cable_friction",
            "bundle_radius",
            "bundle_half_length",
            "gripper_width",
            "gripper_length",
            "gripper_height",
            "gripper_mass",
            "gripper_kp",
            "gripper_speed",
            "pregrasp_drop",
            "start_height",
            "timestep",
            "contact_timeconst",
            "bundle_hold_timeconst",
            "settle_time",
            "settle_velocity_tol",
            "max_path_length",
            "tie_slip_force",
            "tie_play",
            "tie_hold_steps",
            "tie_mass",
            "cable_force_limit",
            "cable_min_bend_radius",
        )
        non_negative = (
            "tie_slide_range",
            "cable_slack",
            "bundle_height_offset",
            "hold_time",
            "start_clearance_x",
            "pregrasp_boot_clearance",
        )
        for name in positive + non_negative:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"SceneConfig.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"SceneConfig.{name} must be finite, got {value!r}")
            if name in positive and value <= 0.0:
                raise ValueError(f"SceneConfig.{name} must be > 0, got {value!r}")
            if name in non_negative and value < 0.0:
                raise ValueError(f"SceneConfig.{name} must be >= 0, got {value!r}")

    def _check_ranges(self) -> None:
        for name, length in (
            ("tab_droop_deg_range", 2),
            ("crop_size", 3),
            ("crop_center_offset", 3),
            ("cable_slack_range", 2),
        ):
            value = getattr(self, name)
            if len(value) != length or not all(
                isinstance(v, (int, float)) and math.isfinite(v) for v in value
            ):
                raise ValueError(f"SceneConfig.{name} must be {length} finite numbers")
        low, high = self.tab_droop_deg_range
        if not 0.0 <= low <= high < 45.0:
            raise ValueError("SceneConfig.tab_droop_deg_range must satisfy 0 <= low <= high < 45")
        low, high = self.cable_slack_range
        if not 0.0 <= low <= high:
            raise ValueError("SceneConfig.cable_slack_range must satisfy 0 <= low <= high")
        if min(self.crop_size) <= 0.0:
            raise ValueError("SceneConfig.crop_size must be positive")
        if self.module_width >= self.port_pitch_x:
            raise ValueError("SceneConfig.module_width must be smaller than port_pitch_x")
        if self.module_height >= self.row_spacing_z:
            raise ValueError("SceneConfig.module_height must be smaller than row_spacing_z")
        if 2.0 * self.cable_radius >= self.cable_segment_length:
            raise ValueError("SceneConfig.cable_radius must be < cable_segment_length / 2")
        if self.tab_tip_length >= self.tab_length or self.tab_tip_width > self.tab_width:
            raise ValueError("SceneConfig tab tip must fit inside the tab")
        if 2.0 * self.tab_side_width >= self.tab_width:
            raise ValueError("SceneConfig.tab_side_width must be < tab_width / 2")
        if self.bundle_center_y >= -self.module_standout:
            raise ValueError("SceneConfig.bundle_center_y must lie in front of the modules")

    # ------------------------------------------------------------------ derived values
    def replace(self, **changes: object) -> SceneConfig:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def changes(self) -> dict:
        """The fields that differ from the default configuration, JSON-ready (what a run's
        summary records, so that any variant shows in it)."""
        default = SceneConfig()
        out = {}
        for field in dataclasses.fields(self):
            value, base = getattr(self, field.name), getattr(default, field.name)
            if isinstance(base, tuple):  # a list or an array given for a tuple field
                value = tuple(float(v) for v in value)
                base = tuple(float(v) for v in base)
            if value != base:
                if dataclasses.is_dataclass(value):
                    value = dataclasses.asdict(value)
                out[field.name] = list(value) if isinstance(value, tuple) else value
        return out

    @classmethod
    def paper_replication(cls, **changes: object) -> SceneConfig:
        """The model the published figures were measured with (soft end holds, slack 2 %
        plus rounding): today's scenes and outcomes bit for bit."""
        return cls(**{**changes, "physics": "paper-replication"})

    @classmethod
    def faithful(cls, **changes: object) -> SceneConfig:
        """Physical ties and sampled slack (``docs/decisions/0019``)."""
        return cls(**{**changes, "physics": "faithful"})

    @classmethod
    def for_physics(cls, physics: str, **changes: object) -> SceneConfig:
        """``SceneConfig(physics=physics, ...)`` (the bench's ``--physics``)."""
        return cls(**{**changes, "physics": physics})

    @property
    def tie_timeconst(self) -> float:
        """Time constant of the tie's hold, limits and friction, tie_hold_steps * timestep."""
        return self.tie_hold_steps * self.timestep

    @property
    def n_ports(self) -> int:
        """Number of ports, n_rows * n_columns."""
        return self.n_rows * self.n_columns

    @property
    def top_row_z(self) -> float:
        """z of the top row centre."""
        return 0.5 * (self.n_rows - 1) * self.row_spacing_z

    def column_x(self, column: int) -> float:
        """x of a port column centre (columns 0..n_columns-1 from left to right)."""
        return (column - 0.5 * (self.n_columns - 1)) * self.port_pitch_x

    def row_z(self, row: int) -> float:
        """z of a row centre (row 0 is the top row)."""
        return self.top_row_z - row * self.row_spacing_z

    @property
    def bundle_x(self) -> float:
        """|x| of the bundle cylinder centres (the switch edges)."""
        return 0.5 * self.n_columns * self.port_pitch_x

    @property
    def rest_shape(self) -> str:
        """The cables' stress-free shape in effect: ``cable_rest_shape`` or the physics
        model's own (:data:`PHYSICS_REST_SHAPE`)."""
        return self.cable_rest_shape or PHYSICS_REST_SHAPE[self.physics]

    @property
    def cable_joint_stiffness(self) -> float:
        """Ball-joint spring constant k = EI / segment_length, N m / rad."""
        return self.cable_bending_stiffness / self.cable_segment_length

    @property
    def cable_armature(self) -> float:
        """Ball-joint armature giving a spring period of cable_joint_period_steps steps."""
        period = self.cable_joint_period_steps * self.timestep
        return self.cable_joint_stiffness * (period / (2.0 * math.pi)) ** 2

    @property
    def gripper_size(self) -> tuple[float, float, float]:
        """Full gripper box extents (width x, length y, height z)."""
        return (self.gripper_width, self.gripper_length, self.gripper_height)
