"""Options several ``tabgrasp`` commands share."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_pulltab_weights_options(parser: argparse.ArgumentParser, when: str = "") -> None:
    parser.add_argument(
        "--segmenter-weights",
        type=Path,
        help=f"{when}a trained pull tab segmenter (default: the shipped one)",
    )
    parser.add_argument(
        "--keypoint-weights",
        type=Path,
        action="append",
        help=f"{when}a trained key point model (default: shipped); repeated: their ensemble, "
        "each mirror-averaged (as shipped)",
    )


def add_rest_shape_option(parser: argparse.ArgumentParser) -> None:
    """``--rest-shape``: the cables' stress-free shape (``SceneConfig.cable_rest_shape``)."""
    from ..sim.config import REST_SHAPES

    parser.add_argument(
        "--rest-shape",
        choices=REST_SHAPES,
        default=None,
        help="the cables' stress-free shape: the routing they are built along or a straight "
        "cord's (default: the physics model's own, routing under paper-replication, straight "
        "under faithful)",
    )


def add_execution_options(
    parser: argparse.ArgumentParser, workers: int = 1, scene_timeout: bool = False
) -> None:
    """``--workers``, ``--backend``, ``--address`` (and ``--scene-timeout``) of an N-item
    command built on :func:`tabgrasp.bench.runner.run_jobs`; read them with
    :func:`backend_from`.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    workers : int
        The default of ``--workers``.
    scene_timeout : bool
        Also add ``--scene-timeout`` (a job past it is recorded as ``timeout``).
    """
    from ..execution import BACKENDS

    parser.add_argument(
        "--workers",
        type=int,
        default=workers,
        help=f"jobs at once: worker processes, or Ray tasks with --backend ray ({workers})",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="where the jobs run: processes on this machine (local, the default) or tasks on a "
        "Ray cluster (ray; pip install tabgrasp[cluster]; docs/cluster.md)",
    )
    parser.add_argument(
        "--address",
        help="with --backend ray: the cluster, host:port or ray://host:port (default: "
        "RAY_ADDRESS, else a cluster of this machine started for the run)",
    )
    if scene_timeout:
        parser.add_argument(
            "--scene-timeout",
            type=float,
            help="with --workers > 1 or --backend ray: record a scene running longer than "
            "this (s) as 'timeout'",
        )


def backend_from(args: argparse.Namespace):
    """The :class:`tabgrasp.execution.Backend` of :func:`add_execution_options`' options.

    Raises
    ------
    ValueError
        ``--address`` without ``--backend ray``.
    """
    from ..execution import Backend

    return Backend(args.backend, args.address)
