"""
Compiled geometric kernels of tabgrasp (private; use the tabgrasp package).
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Camera', 'CubicSpline3', 'KDTree', 'Plan', 'PlannerConfig', 'TracingOptions', 'densify_polyline', 'plan_approach', 'plan_over_cables', 'plan_pregrasp', 'plan_straight', 'pushing_rules_allow', 'reconstruct_local', 'select_target_cable', 'straight_line', 'trace_cables', 'triangulate', 'triangulate_robust']
class Camera:
    """
    Pinhole camera in the OpenCV convention.
    """
    @staticmethod
    def from_opencv(K: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 3]"], R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 3]"], t: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], width: typing.SupportsInt | typing.SupportsIndex, height: typing.SupportsInt | typing.SupportsIndex) -> Camera:
        """
        Camera from OpenCV extrinsics x_camera = R @ x_world + t.
        """
    def __init__(self, K: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 3]"], T_world_camera: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[4, 4]"], width: typing.SupportsInt | typing.SupportsIndex, height: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def depth(self, points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Camera-frame z (N,) of world points (N, 3).
        """
    def project(self, points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"]:
        """
        Pixels (N, 2) of world points (N, 3); NaN behind the camera.
        """
    def projection_matrix(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 4]"]:
        """
        (3, 4) matrix K [R | t].
        """
    def ray_directions(self, pixels: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
        """
        World unit directions (N, 3) of the rays through pixels (N, 2).
        """
    def visible(self, points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"]) -> typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, 1]"]:
        """
        True (N,) where a point is in front and inside the image.
        """
    @property
    def K(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]:
        ...
    @property
    def T_world_camera(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 4]"]:
        ...
    @property
    def center(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        ...
    @property
    def height(self) -> int:
        ...
    @property
    def width(self) -> int:
        ...
class KDTree:
    """
    k-d tree over (N, 3) points (nanoflann, no copy).
    """
    def __init__(self, points: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], leaf_size: typing.SupportsInt | typing.SupportsIndex = 10) -> None:
        ...
    def knn(self, queries: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], k: typing.SupportsInt | typing.SupportsIndex) -> tuple:
        """
        k nearest: (indices (Q, k) int64, squared distances (Q, k)).
        """
    def radius(self, queries: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], radius: typing.SupportsFloat | typing.SupportsIndex) -> tuple:
        """
        CSR neighbour lists: (offsets (Q+1,), indices (M,), squared distances (M,)).
        """
    @property
    def points(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def size(self) -> int:
        ...
class CubicSpline3:
    """
    Clamped cubic B-spline in 3D, parameter in [0, 1].
    """
    @staticmethod
    def fit(points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], n_control: typing.SupportsInt | typing.SupportsIndex = 0, smoothing: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> tuple[CubicSpline3, numpy.ndarray]:
        """
        Least-squares fit; returns (spline, chord-length parameters (N,)).
        """
    def __init__(self, knots: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], control_points: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 3]"]) -> None:
        ...
    def evaluate(self, t: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
        """
        Points (M, 3) at parameters t (M,).
        """
    def project(self, points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"]) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]]:
        """
        (distances (N,), parameters (N,), closest points (N, 3)).
        """
    def tangent(self, t: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
        """
        Derivatives dC/dt (M, 3) at parameters t (M,).
        """
    @property
    def control_points(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
        ...
    @property
    def knots(self) -> list[float]:
        ...
    @property
    def length(self) -> float:
        ...
class PlannerConfig:
    """
    Planner settings (see tabgrasp.PlannerConfig).
    """
    avoid_contact: bool
    clear_above: bool
    refuse_slide_under: bool
    validate_smoothing: bool
    @staticmethod
    def paper() -> PlannerConfig:
        """
        The paper's planner: every improvement off.
        """
    @staticmethod
    def shipped() -> PlannerConfig:
        """
        The shipped recipe (planner name 'tabgrasp').
        """
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        """
        Raise ValueError for a setting the planner refuses.
        """
    @property
    def connectivity(self) -> int:
        ...
    @connectivity.setter
    def connectivity(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def contact_weight(self) -> float:
        ...
    @contact_weight.setter
    def contact_weight(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def crop_growth(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        ...
    @crop_growth.setter
    def crop_growth(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def crop_offset(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        ...
    @crop_offset.setter
    def crop_offset(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def crop_size(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        ...
    @crop_size.setter
    def crop_size(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def index_cell(self) -> float:
        ...
    @index_cell.setter
    def index_cell(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_expansions(self) -> int:
        ...
    @max_expansions.setter
    def max_expansions(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def max_setback(self) -> float:
        ...
    @max_setback.setter
    def max_setback(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def point_inflation(self) -> float:
        ...
    @point_inflation.setter
    def point_inflation(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rear_margin(self) -> float:
        ...
    @rear_margin.setter
    def rear_margin(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def resolution(self) -> float:
        ...
    @resolution.setter
    def resolution(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rule2_above(self) -> float:
        ...
    @rule2_above.setter
    def rule2_above(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rule2_ahead(self) -> float:
        ...
    @rule2_ahead.setter
    def rule2_ahead(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rule2_side_margin(self) -> float:
        ...
    @rule2_side_margin.setter
    def rule2_side_margin(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def trajectory_step(self) -> float:
        ...
    @trajectory_step.setter
    def trajectory_step(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Plan:
    @property
    def cost(self) -> float:
        ...
    @property
    def expansions(self) -> int:
        ...
    @property
    def final_segment(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
        ...
    @property
    def message(self) -> str:
        ...
    @property
    def obstacle_points_used(self) -> int:
        ...
    @property
    def planning_time_s(self) -> float:
        ...
    @property
    def smoothing_kept(self) -> bool:
        ...
    @property
    def status(self) -> str:
        ...
    @property
    def target_points_used(self) -> int:
        ...
    @property
    def trajectory(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
        ...
    @property
    def waypoints(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
        ...
class TracingOptions:
    """
    Settings of trace_cables (see tracing.hpp).
    """
    def __init__(self) -> None:
        ...
    @property
    def cone_angle(self) -> float:
        ...
    @cone_angle.setter
    def cone_angle(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def core_radius(self) -> float:
        ...
    @core_radius.setter
    def core_radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def crossing_cone_angle(self) -> float:
        ...
    @crossing_cone_angle.setter
    def crossing_cone_angle(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def crossing_share(self) -> float:
        ...
    @crossing_share.setter
    def crossing_share(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def direction_agreement(self) -> float:
        ...
    @direction_agreement.setter
    def direction_agreement(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def group_radius(self) -> float:
        ...
    @group_radius.setter
    def group_radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_gap(self) -> float:
        ...
    @max_gap.setter
    def max_gap(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_link_angle(self) -> float:
        ...
    @max_link_angle.setter
    def max_link_angle(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_points(self) -> int:
        ...
    @max_points.setter
    def max_points(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def min_cable_length(self) -> float:
        ...
    @min_cable_length.setter
    def min_cable_length(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def min_neighbours(self) -> int:
        ...
    @min_neighbours.setter
    def min_neighbours(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def min_segment_points(self) -> int:
        ...
    @min_segment_points.setter
    def min_segment_points(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def radius(self) -> float:
        ...
    @radius.setter
    def radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def ratio(self) -> float:
        ...
    @ratio.setter
    def ratio(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def spacing(self) -> float:
        ...
    @spacing.setter
    def spacing(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def tangent_window(self) -> float:
        ...
    @tangent_window.setter
    def tangent_window(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
def densify_polyline(points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], spacing: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
    ...
def plan_approach(target_points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], obstacle_points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], final_goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], gripper_size: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], config: PlannerConfig, cable_radius: typing.SupportsFloat | typing.SupportsIndex) -> Plan:
    """
    The plan with every improvement the config turns on.
    """
def plan_over_cables(target_points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], obstacle_points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], final_goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], gripper_size: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], config: PlannerConfig, cable_radius: typing.SupportsFloat | typing.SupportsIndex) -> Plan | None:
    """
    The plan over the cables above the goal, or None when none is over the footprint.
    """
def plan_pregrasp(target_points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], obstacle_points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], final_goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], gripper_size: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], config: PlannerConfig) -> Plan:
    ...
def plan_straight(start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], final_goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], step: typing.SupportsFloat | typing.SupportsIndex) -> Plan:
    ...
def pushing_rules_allow(target_points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], obstacle_points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], end: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], gripper_size: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], goal: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], config: PlannerConfig) -> bool:
    """
    Whether one move start -> end of the tip obeys the rules (crop around goal).
    """
def reconstruct_local(cameras: collections.abc.Sequence[Camera], masks: collections.abc.Sequence[typing.Annotated[numpy.typing.ArrayLike, numpy.uint8]], reference: typing.SupportsInt | typing.SupportsIndex, near: typing.SupportsFloat | typing.SupportsIndex, far: typing.SupportsFloat | typing.SupportsIndex, step: typing.SupportsFloat | typing.SupportsIndex, min_views: typing.SupportsInt | typing.SupportsIndex, workspace_lower: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None, workspace_upper: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None, max_samples: typing.SupportsInt | typing.SupportsIndex, threads: typing.SupportsInt | typing.SupportsIndex, colour_images: collections.abc.Sequence[typing.Annotated[numpy.typing.ArrayLike, numpy.uint8]], colour_tolerance: typing.SupportsFloat | typing.SupportsIndex, min_colour_views: typing.SupportsInt | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"], typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 2]"], int, bool]:
    """
    Ray-cast the reference mask: (points (N, 3), pixels (N, 2), samples tested, budget hit).
    """
def select_target_cable(clouds: collections.abc.Sequence[typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 3]"]], k5: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> tuple[int, list[float]]:
    ...
def straight_line(start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], end: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], step: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]:
    ...
def trace_cables(points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]", "flags.c_contiguous"], options: TracingOptions) -> dict:
    """
    Trace cables: dict of cables [(centre line (M, 3), spline, indices, segments)], labels (N,), obstacle_indices, eigenvalues (N, 3), directions (N, 3), linearity (N,), kinds (N,).
    """
def triangulate(cameras: collections.abc.Sequence[Camera], pixels: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], max_iterations: typing.SupportsInt | typing.SupportsIndex = 10, min_ray_angle: typing.SupportsFloat | typing.SupportsIndex = 0.001) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.uint8], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"]]:
    """
    Triangulate N points from V views.
    
    pixels is (V * N, 2), view-major. Returns (points (N, 3), reprojection_error (N, V),
    status (N,) uint8: 0 ok, 1 behind a camera, 2 parallel rays, 3 ill-conditioned,
    linear_points (N, 3)).
    """
def triangulate_robust(cameras: collections.abc.Sequence[Camera], pixels: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], inlier_px: typing.SupportsFloat | typing.SupportsIndex, max_iterations: typing.SupportsInt | typing.SupportsIndex = 10, min_ray_angle: typing.SupportsFloat | typing.SupportsIndex = 0.001, min_pair_angle: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.uint8], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 3]"], typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, n]"]]:
    """
    Triangulate N points from V views, each from the views that agree within inlier_px.
    
    As triangulate, plus inliers (N, V) bool: the views each point was solved from (none when no
    two views agree; then the all-view solution is kept). A pair of views whose rays meet at
    less than min_pair_angle (radians) proposes no point.
    """
