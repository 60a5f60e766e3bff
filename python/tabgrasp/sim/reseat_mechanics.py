"""The latches, jaws and module records of a reseat scene (mixed into
:class:`tabgrasp.sim.Scene`; without ``SceneConfig.reseat`` every part is empty and costs
nothing).

The latch of each module is a state machine run before every physics step. A seated module
is latched: a stiff equality holds its slide at 0, so the gripper's pushes never move it.
Once the latch pulls back with more than ``extraction_force`` it is switched off (the tab
has released it): the module slides against ``connector_force`` within
``connector_travel`` of the seat and ``cage_friction`` beyond. Pushed back to within
``latch_engage`` of the seat it latches again.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .reseat_build import JAW_SIDES

__all__ = ["ReseatMechanics"]

_STOW_FORCE = 5.0  # N: the jaw motors close the pads to their stowed stop (in 0.1 s)


class ReseatMechanics:
    """Modules on latched slides and the two-jaw gripper (read by :mod:`.reseat`)."""

    def _index_reseat(self) -> None:
        model = self.model
        self._gripper_geoms = np.array([self._gripper_geom])
        self._module_qpos = np.zeros(0, dtype=int)
        self._module_dofs = np.zeros(0, dtype=int)
        self._jaw_dofs = np.zeros(0, dtype=int)
        if self.config.reseat is None:
            return
        slides = [model.joint(f"module{i}_slide") for i in range(self.n_cables)]
        self._module_qpos = np.array([j.qposadr[0] for j in slides])
        self._module_dofs = np.array([j.dofadr[0] for j in slides])
        self._latch_eqs = np.array(
            [model.equality(f"module{i}_latch").id for i in range(self.n_cables)]
        )
        jaws = [model.joint("gripper_lift")] + [model.joint(f"gripper_jaw_{s}") for s in JAW_SIDES]
        self._jaw_qpos = np.array([j.qposadr[0] for j in jaws])
        self._jaw_dofs = np.array([j.dofadr[0] for j in jaws])
        self._lift_ctrl = model.actuator("gripper_lift_servo").id
        self._jaw_ctrl = np.array([model.actuator(f"gripper_jaw_{s}_motor").id for s in JAW_SIDES])
        self._pad_geoms = np.array([model.geom(f"gripper_pad_{s}").id for s in JAW_SIDES])
        self._gripper_geoms = np.concatenate([self._gripper_geoms, self._pad_geoms])
        target = self.target_cable
        target_geoms = [model.geom(f"module{target}").id]
        target_geoms += [g for g in range(model.ngeom) if self._geom_tab[g] == target]
        self._target_module_geoms = np.array(target_geoms)

    # ------------------------------------------------------------------ per run
    def _reset_reseat(self) -> None:
        """Latch every module, stow the jaws, clear the run's module and jaw records."""
        n = self.n_cables
        self._module_max_out = np.zeros(n)
        self._pad_touches: list[set[int]] = [set(), set()]
        self._jaws_touched_cables: set[int] = set()
        self._cable_gripper_dist = np.full(n, np.inf)
        if self.config.reseat is None:
            return
        self._latched = np.ones(n, dtype=bool)
        self._latch_armed = np.zeros(n, dtype=bool)
        self.data.eq_active[self._latch_eqs] = 1
        self.model.dof_frictionloss[self._module_dofs] = 0.0
        self.data.ctrl[self._lift_ctrl] = 0.0
        self.data.ctrl[self._jaw_ctrl] = -_STOW_FORCE

    def _update_latches(self) -> None:
        """The latch state machine (module docstring), before a step."""
        reseat = self.config.reseat
        out = self.data.qpos[self._module_qpos]
        # the latch's force on the slide: negative while it holds a pulled module back
        released = self._latched & (self.latch_force() < -reseat.extraction_force)
        # re-latching needs the module to have left the latch first (hysteresis: a module
        # that has just broken away is still within latch_engage of the seat)
        self._latch_armed |= ~self._latched & (out > 2.0 * reseat.latch_engage)
        engaged = ~self._latched & self._latch_armed & (out <= reseat.latch_engage)
        self._latch_armed &= ~engaged
        if released.any() or engaged.any():
            self._latched = (self._latched & ~released) | engaged
            self.data.eq_active[self._latch_eqs] = self._latched
        friction = np.where(
            out < reseat.connector_travel, reseat.connector_force, reseat.cage_friction
        )
        self.model.dof_frictionloss[self._module_dofs] = np.where(self._latched, 0.0, friction)

    def _record_reseat(self) -> None:
        """After a step: how far each module has come out, what the pads touch."""
        np.maximum(self._module_max_out, self.module_out(), out=self._module_max_out)
        data = self.data
        if data.ncon == 0:
            return
        geoms = data.contact.geom
        gripper = np.isin(geoms, self._gripper_geoms)
        with_gripper = gripper.any(axis=1)
        if with_gripper.any():
            partners = np.where(gripper[with_gripper], -1, geoms[with_gripper]).max(axis=1)
            cables = self._geom_cable[partners]
            on_cable = cables >= 0
            np.minimum.at(
                self._cable_gripper_dist,
                cables[on_cable],
                data.contact.dist[with_gripper][on_cable],
            )
        for side, pad in enumerate(self._pad_geoms):
            mine = (geoms == pad).any(axis=1)
            if not mine.any():
                continue
            partners = geoms[mine].sum(axis=1) - pad
            self._pad_touches[side].update(int(g) for g in partners)
            cables = self._geom_cable[partners]
            obstacle = cables[(cables >= 0) & (cables != self.target_cable)]
            self._jaws_touched_cables.update(int(c) for c in obstacle)

    # ------------------------------------------------------------------ queries
    def module_out(self) -> np.ndarray:
        """(n_cables,) how far each module is out of its port, m (zeros without reseat)."""
        if not self._module_qpos.size:
            return np.zeros(self.n_cables)
        return self.data.qpos[self._module_qpos].copy()

    def module_latched(self) -> np.ndarray:
        """(n_cables,) whether each module is latched (all True without reseat)."""
        if self.config.reseat is None:
            return np.ones(self.n_cables, dtype=bool)
        return self._latched.copy()

    def latch_force(self) -> np.ndarray:
        """(n_cables,) force of each latch on its slide now, N (0 where unlatched; negative
        while it holds a module that is pulled out)."""
        data = self.data
        rows = data.ne
        force = np.bincount(
            data.efc_id[:rows], weights=data.efc_force[:rows], minlength=self.model.neq
        )
        return force[self._latch_eqs]

    def jaw_state(self) -> dict:
        """Lift (m) and each jaw's opening (m) now."""
        lift, left, right = self.data.qpos[self._jaw_qpos]
        return {"lift": float(lift), "left": float(left), "right": float(right)}

    def pad_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """World (min, max) corners of each pad now (they stay world-aligned)."""
        half = 0.5 * np.array(self.config.reseat.pad_size)
        centres = self.data.geom_xpos[self._pad_geoms]
        return [(c - half, c + half) for c in centres]

    def clear_pad_touches(self) -> None:
        """Forget what the pads touched so far (the trial reads them per stage)."""
        self._pad_touches = [set(), set()]

    def pads_on_target(self) -> list[bool]:
        """Whether each pad has touched the target's module or tab since the last clear."""
        target = set(int(g) for g in self._target_module_geoms)
        return [bool(touches & target) for touches in self._pad_touches]

    def cable_gripper_distance(self) -> np.ndarray:
        """(n_cables,) deepest contact (most negative distance, m) of the gripper box or a
        pad with each cable since the last reset; inf: never touched."""
        return self._cable_gripper_dist.copy()

    def jaws_touched_cables(self) -> list[int]:
        """Obstacle cables a pad has touched since the last reset."""
        return sorted(self._jaws_touched_cables)

    def _modules_moved(self) -> int:
        """Modules other than the target that have come out more than the tolerance."""
        if self.config.reseat is None:
            return 0
        moved = self._module_max_out > self.config.reseat.module_move_tolerance
        moved[self.target_cable] = False
        return int(moved.sum())

    # ------------------------------------------------------------------ commands
    def command_jaws(self, lift: float | None = None, grip: str | None = None) -> None:
        """Set the lift servo's target (m above stowed) and/or the jaws: 'open', 'close'
        (``grip_force`` each) or 'stow' (a light close against the stops)."""
        reseat = self.config.reseat
        if reseat is None:
            raise ValueError("the scene has no jaws: build it with SceneConfig(reseat=...)")
        if lift is not None:
            if not 0.0 <= lift <= reseat.max_lift:
                raise ValueError(f"lift must be in [0, {reseat.max_lift}] m, got {lift!r}")
            self.data.ctrl[self._lift_ctrl] = lift
        forces = {"open": reseat.grip_force, "close": -reseat.grip_force, "stow": -_STOW_FORCE}
        if grip is not None:
            if grip not in forces:
                raise ValueError(f"grip must be one of {sorted(forces)}, got {grip!r}")
            self.data.ctrl[self._jaw_ctrl] = forces[grip]

    def wait(self, seconds: float) -> None:
        """Step the physics for ``seconds`` with every command held."""
        steps = int(np.ceil(seconds / self.model.opt.timestep))
        target = self.data.ctrl[self._gripper_ctrl].copy()
        for _ in range(steps):
            self._step_towards(target)

    def pad_exit_lift(self) -> float:
        """Lift at which the pads' bottoms clear the gripper box top."""
        return 0.5 * self.config.gripper_height + 0.5 * self.config.reseat.pad_size[2] + 1e-4

    def _mj_step(self) -> None:
        if self.config.reseat is not None:
            self._update_latches()
        mujoco.mj_step(self.model, self.data)
        if self.config.reseat is not None:
            self._record_reseat()
