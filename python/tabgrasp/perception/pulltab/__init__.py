"""Pull tab detection from a stereo pair: segment, key points, refine, triangulate.

For each view (no simulator here: what a real robot knows is the port's hinge, from the
switch model and calibration):

1. the first prompt (:func:`tabgrasp.perception.prompts.first_prompt`): the projected
   expected tab region as the box and one background point;
2. the crop: the ``crop_size`` square centred on the box, shifted into the image
   (:func:`tabgrasp.switch.crop_origin`, the rule the training data were cut by, so the
   networks see what they were trained on);
3. segment (any ``segment(image, box, points, labels) -> mask`` segmenter: ours or SAM), then
   the key points k1..k5 on the segmented crop (the model's quick answer where it has one:
   they only place the next prompt);
4. the refined prompt (:func:`tabgrasp.perception.prompts.refined_prompt`: background at the
   centre of k1..k4, foreground at the midpoints of k3-k5 and k4-k5, the box kept), segment
   again, key points again (the model's full answer).

The refined key points of all views are triangulated (:mod:`.triangulate`): each point from
the views that agree on it within ``max_reprojection_px`` (rejected, ``ok`` False, when no
two views agree), then refined over its inlier views, each weighted by the key point
network's spread there. Views of several rig poses: detect each pose's pair, then
:func:`merge_detections`; :mod:`.look` takes the poses and merges them.
"""

from .config import GOAL_KEYPOINTS, DetectionConfig, PullTab, keypoint_confidence
from .detect import detect_pulltab
from .models import describe_model, load_pulltab_models, load_trained_models
from .triangulate import merge_detections

__all__ = [
    "DetectionConfig",
    "GOAL_KEYPOINTS",
    "PullTab",
    "describe_model",
    "detect_pulltab",
    "keypoint_confidence",
    "load_pulltab_models",
    "load_trained_models",
    "merge_detections",
]
