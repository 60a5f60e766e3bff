"""The gripper's goals from a pull tab's key points: the pre-grasp p_p and the grasp p_f.

One rule for both sides of the simulator: the scene computes its true goals from the true
key points and the switch model at the true pose, the robot from the key points it detected
and the switch model at the pose it estimated, with the same code.

* ``p_p`` is ``pregrasp_drop`` below the tab tip k5, but no higher than the *ceiling*: the
  tip height at which the gripper's top face passes ``boot_clearance`` under the target
  cable's boot. The gripper moves from ``p_p`` straight to ``p_f`` (the paper: "linearly"),
  so a ``p_p`` above the ceiling runs the gripper into the boot (tabs that rise towards
  their tip put k5 up to 7 mm above where the fixed drop stays clear).
* ``p_f`` lies below the middle of k1, k2 (where the tab leaves the module) at the height
  of ``p_p``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["GoalRule", "grasp_goals"]


@dataclass(frozen=True)
class GoalRule:
    """What the goals depend on besides the key points and the hinge (all m).

    Attributes
    ----------
    pregrasp_drop : float
        ``p_p`` is this far below k5 unless the ceiling is lower.
    ceiling_below_hinge : float
        The ceiling lies this far below the hinge (the centre of the module's top front
        edge): half the module's height (down to the boot's axis at the module's centre),
        the boot's radius, half the gripper's height and the clearance.
    """

    pregrasp_drop: float
    ceiling_below_hinge: float

    @classmethod
    def from_config(cls, config) -> GoalRule:
        """The rule of a :class:`tabgrasp.sim.SceneConfig` (its switch, cable and gripper)."""
        below = (
            0.5 * config.module_height
            + config.cable_radius
            + 0.5 * config.gripper_height
            + config.pregrasp_boot_clearance
        )
        return cls(float(config.pregrasp_drop), float(below))

    def __post_init__(self) -> None:
        if not (np.isfinite(self.pregrasp_drop) and self.pregrasp_drop >= 0):
            raise ValueError(f"pregrasp_drop must be finite and >= 0, got {self.pregrasp_drop}")
        if not np.isfinite(self.ceiling_below_hinge):
            raise ValueError(f"ceiling_below_hinge must be finite, got {self.ceiling_below_hinge}")


def grasp_goals(
    keypoints: np.ndarray, rule: GoalRule, hinge: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``p_p`` and ``p_f`` of a tab.

    Parameters
    ----------
    keypoints : (5, 3) array
        k1..k5, m, world.
    rule : GoalRule
    hinge : (3,) array
        The target port's hinge, m (:func:`tabgrasp.switch.port_hinge`; the robot's comes
        from its estimated switch pose).

    Returns
    -------
    pp, pf : (3,) arrays
        m; ``pf`` at the height of ``pp``.

    Raises
    ------
    ValueError
        For keypoints that are not (5, 3) or a hinge that is not a finite (3,).
    """
    keypoints = np.asarray(keypoints, dtype=float)
    if keypoints.shape != (5, 3):
        raise ValueError(f"keypoints must be (5, 3), got {keypoints.shape}")
    hinge = np.asarray(hinge, dtype=float)
    if hinge.shape != (3,) or not np.isfinite(hinge).all():
        raise ValueError(f"hinge must be a finite (3,) point, got {hinge!r}")
    ceiling = hinge[2] - rule.ceiling_below_hinge
    pp = keypoints[4] - np.array([0.0, 0.0, rule.pregrasp_drop])
    pp[2] = min(pp[2], ceiling)
    k1, k2 = keypoints[0], keypoints[1]
    pf = np.array([0.5 * (k1[0] + k2[0]), 0.5 * (k1[1] + k2[1]), pp[2]])
    return pp, pf
