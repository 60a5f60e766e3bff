"""Settings of the reseat task: transceivers that slide in their cages, the jaws that grasp.

SI units (m, s, kg, N). Sources:

* "SFF-8432" - the SFP+ mechanical specification: insertion force at most 18 N, withdrawal
  at most 12.5 N, retention (latched, pulled by the body) 90-170 N.
* "SFF-8661" - the QSFP+ module specification, the form factor of our 18.35 mm modules; its
  limits are of the same kind and larger (insertion about 40 N, extraction about 30 N, as we
  recall them: not checked against the text here).
* "choice" - ours, with the reason next to the field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

__all__ = ["ReseatConfig"]


@dataclass(frozen=True)
class ReseatConfig:
    """The movable transceivers and the two-jaw gripper of ``SceneConfig(reseat=...)``.

    Attributes
    ----------
    module_mass : float
        0.02 kg (a QSFP28 module weighs 15-25 g).
    extraction_force : float
        Pull along the module (y) at which a seated module breaks away, 20 N: the pull tab
        releases the latch and the card-edge contacts let go (SFF-8432 withdrawal 12.5 N,
        SFF-8661 about 30 N: a typical module between them). Below it the module holds: the
        gripper's pushes (a newton or less) never move it.
    connector_travel : float
        The 2 mm next to the seat over which the card-edge contacts engage (choice: contact
        wipe and latch ramp are a few millimetres).
    connector_force : float
        Resistance of an unlatched module within ``connector_travel``, either way, 15 N
        (SFF-8432: insertion at most 18 N; SFF-8661 about 40 N).
    cage_friction : float
        Resistance once out of the connector, 3 N (choice: sheet-metal cage springs).
    latch_engage : float
        A module pushed to within 0.3 mm of the seated position latches again (choice: the
        latch drops into its window at the end of the travel).
    end_stop : float
        The cage lets a module come out at most 15 mm (choice: a reseat needs 5-10 mm; the
        stop keeps a runaway pull from freeing the module, as the issue asks).
    pull_distance : float
        How far the task pulls the module out, 7 mm: disconnected (beyond
        ``connector_travel``), not removed.
    seated_tolerance : float
        Reseated: back within 0.5 mm of the seated position and latched.
    module_move_tolerance : float
        Another module moved more than 0.5 mm is harm.
    grip_force : float
        Closing force of each jaw, 25 N (choice: pad friction 1 then holds 50 N along the
        tab, over twice the extraction force; small grippers give 20-200 N).
    pad_friction : float
        Sliding friction of the jaw pads, 1.0 (rubber on plastic).
    pad_size : tuple of float
        Full extents of each jaw pad, 1.5 (x) x 10 (y) x 4 (z) mm (choice). Closed, both pads
        lie inside the gripper box (the planner's envelope while the gripper is open).
    pad_open_gap : float
        Distance between the open pads' inner faces, 15 mm: wider than the widest tab
        (12 mm) plus a millimetre either side.
    pad_setback : float
        The pads' front is 2 mm behind the gripper tip (choice: they then stay clear of
        the module front face at p_f).
    max_lift : float
        Longest lift of the pads above their stowed place in the box, 25 mm.
    max_pull_force : float
        The robot gives up a pull (or a push) once its servo would need more than 45 N
        (choice: above the extraction and connector forces, below the 90 N retention force:
        a latch that did not release is not forced).
    stage_hold : float
        Rest after each stage's motion, 0.1 s (choice: the module and the jaws settle in
        tens of milliseconds).
    jaw_time : float
        Time given to the jaws to open or close, 0.15 s.
    """

    module_mass: float = 0.02
    extraction_force: float = 20.0
    connector_travel: float = 0.002
    connector_force: float = 15.0
    cage_friction: float = 3.0
    latch_engage: float = 0.0003
    end_stop: float = 0.015
    pull_distance: float = 0.007
    seated_tolerance: float = 0.0005
    module_move_tolerance: float = 0.0005
    grip_force: float = 25.0
    pad_friction: float = 1.0
    pad_size: tuple[float, float, float] = (0.0015, 0.010, 0.004)
    pad_open_gap: float = 0.015
    pad_setback: float = 0.002
    max_lift: float = 0.025
    max_pull_force: float = 45.0
    stage_hold: float = 0.1
    jaw_time: float = 0.15

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            values = value if isinstance(value, tuple) else (value,)
            if field.name == "pad_size" and len(values) != 3:
                raise ValueError("ReseatConfig.pad_size must be 3 numbers")
            for number in values:
                if isinstance(number, bool) or not isinstance(number, (int, float)):
                    raise ValueError(f"ReseatConfig.{field.name} must be numbers, got {value!r}")
                if not math.isfinite(number) or number <= 0.0:
                    raise ValueError(f"ReseatConfig.{field.name} must be finite and > 0")
        if not self.latch_engage < self.connector_travel < self.pull_distance < self.end_stop:
            raise ValueError(
                "ReseatConfig needs latch_engage < connector_travel < pull_distance < end_stop"
            )
        if self.max_pull_force <= max(self.extraction_force, self.connector_force):
            raise ValueError(
                "ReseatConfig.max_pull_force must exceed extraction_force and connector_force"
            )

    def replace(self, **changes: object) -> ReseatConfig:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
