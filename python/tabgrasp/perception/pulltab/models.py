"""The pull tab models: the shipped segmenter and key point pair, or trained weights files."""

from __future__ import annotations

import functools
from pathlib import Path

from ..._runtime import check_models_before_render


def load_pulltab_models(segmenter_weights=None, keypoint_weights=None) -> tuple:
    """The shipped segmenter and key point model, or those of the given weights files.

    It may be called before or after a MuJoCo render (:mod:`tabgrasp._runtime`, rule 2).
    The shipped models are loaded once per process; given files are read at each call.

    Parameters
    ----------
    segmenter_weights : path, optional
        A segmenter trained by ``tabgrasp train pulltab-seg`` (None: the shipped one).
    keypoint_weights : path or sequence of paths, optional
        Key point networks trained by ``tabgrasp train keypoints`` (None or empty: the
        shipped pair); several: their :class:`~tabgrasp.models.keypoints.KeypointEnsemble`,
        each mirror-averaged, as the shipped pair.

    Returns
    -------
    segmenter : tabgrasp.models.PullTabSegmenter
    keypoint_model : tabgrasp.models.keypoints.KeypointEnsemble or KeypointDetector
        By default the shipped pair of key point networks, averaged.

    Raises
    ------
    ValueError
        A given file does not exist or is not a valid weights file of its model.
    """
    segmenter, keypoint_model = load_trained_models(segmenter_weights, keypoint_weights)
    if segmenter is None or keypoint_model is None:
        shipped_segmenter, shipped_keypoints = _shipped_models()
        segmenter = shipped_segmenter if segmenter is None else segmenter
        keypoint_model = shipped_keypoints if keypoint_model is None else keypoint_model
    return segmenter, keypoint_model


def load_trained_models(segmenter_weights=None, keypoint_weights=None) -> tuple:
    """The segmenter and key point model of trained weights files, each None where no file
    is given (see :func:`load_pulltab_models`, which puts the shipped ones there).

    Raises
    ------
    ValueError
        A given file does not exist (or is not a valid weights file of its model).
    """
    if isinstance(keypoint_weights, (str, Path)):
        keypoint_weights = [keypoint_weights]
    keypoint_weights = list(keypoint_weights or [])
    for given in [segmenter_weights, *keypoint_weights]:
        if given is not None and not Path(given).is_file():
            raise ValueError(f"weights file {given} does not exist")
    if segmenter_weights is None and not keypoint_weights:
        return None, None  # nothing to read: the shipped models' cache has its own check
    check_models_before_render()
    from ...models.keypoints import KeypointDetector, KeypointEnsemble
    from ...models.pulltab_seg import PullTabSegmenter

    segmenter = None if segmenter_weights is None else PullTabSegmenter.load(segmenter_weights)
    keypoints = None
    if len(keypoint_weights) == 1:
        keypoints = KeypointDetector.load(keypoint_weights[0])
    elif keypoint_weights:  # the ensemble's default mirroring: the shipped pair's
        keypoints = KeypointEnsemble.load(keypoint_weights)
    return segmenter, keypoints


@functools.lru_cache(maxsize=1)
def _shipped_models() -> tuple:
    check_models_before_render()
    from ...models.keypoints import KeypointEnsemble
    from ...models.pulltab_seg import PullTabSegmenter

    return PullTabSegmenter.load(), KeypointEnsemble.load()


def describe_model(model) -> dict:
    """Class, architecture, training command, payload hash and inference runtime
    (``runtime_used``) of a loaded model (of an ensemble: its class, which members are
    mirror-averaged, and each member's description under ``members``)."""
    if hasattr(model, "members"):
        return {
            "class": type(model).__name__,
            "mirrored": list(getattr(model, "mirrored", [])),
            "members": [describe_model(m) for m in model.members],
        }
    header = getattr(model, "header", {}) or {}
    return {
        "class": type(model).__name__,
        "architecture": header.get("architecture"),
        "command": header.get("metadata", {}).get("command"),
        "payload_sha256": header.get("payload_sha256"),  # tells apart two runs of one command
        "runtime": getattr(model, "runtime_used", None),  # None before its first call
    }
