"""Training loops of the learned models (PyTorch); they take data sets, never a simulator.

* the cable segmenter: :mod:`.cable_segmenter` (``tabgrasp train cable-seg``), its crops and
  backgrounds :mod:`.cable_crops`, on :mod:`tabgrasp.datasets.cables`;
* the pull tab models: :mod:`.pulltab_runs` (``tabgrasp train keypoints``,
  ``tabgrasp train pulltab-seg``), the batches :mod:`.pulltab_data`, the loop
  :mod:`.pulltab_fit`, the scores :mod:`.pulltab_eval`, on the data sets of
  :func:`tabgrasp.datasets.generate_pulltab_dataset`;
* shared: the settings :mod:`.config`, deterministic torch, the schedule and the mask IoU
  :mod:`.common`, stopping and resuming :mod:`.checkpoints`.

The networks, their inference and the shipped weights are :mod:`tabgrasp.models`.
"""

from .cable_segmenter import train_cable_segmenter
from .common import DARK_LEVEL, deterministic_torch, mask_iou, warmup_cosine, with_overrides
from .config import SEGMENTER_DEFAULTS, PullTabTrainConfig, TrainConfig
from .pulltab_data import PullTabArrays, ensure_dataset
from .pulltab_eval import evaluate_keypoints, evaluate_segmenter
from .pulltab_fit import fit_keypoints, fit_segmenter
from .pulltab_runs import train_keypoint_model, train_pulltab_segmenter

__all__ = [
    "DARK_LEVEL",
    "SEGMENTER_DEFAULTS",
    "PullTabArrays",
    "PullTabTrainConfig",
    "TrainConfig",
    "deterministic_torch",
    "ensure_dataset",
    "evaluate_keypoints",
    "evaluate_segmenter",
    "fit_keypoints",
    "fit_segmenter",
    "mask_iou",
    "train_cable_segmenter",
    "train_keypoint_model",
    "train_pulltab_segmenter",
    "warmup_cosine",
    "with_overrides",
]
