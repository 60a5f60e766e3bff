"""The Ray backend (tabgrasp.execution) against a real Ray cluster of this machine: the same
outcomes as the local pool scene by scene, the same data set whatever the workers, crashed
and hung tasks recorded, and clear errors for a bad backend."""

import json
import os
import secrets
import sys
import time

import numpy as np
import pytest

# Not importorskip: `make` installs the cluster extra, so a missing Ray fails CI here.
import ray
import test_runner
from test_runner import (
    crash_on_three,
    fail_on_one,
    failure_rows,
    hang_on_two,
    with_side_result,
)

from tabgrasp.bench.runner import read_rows, run_jobs
from tabgrasp.cli import main
from tabgrasp.execution import Backend
from tabgrasp.execution.ray_tasks import start_node, stop_node

# The jobs of test_runner, sent by value: Ray's workers cannot import a test module.
ray.cloudpickle.register_pickle_by_value(test_runner)


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """A one-node cluster (2 CPUs), `ray start --head` on 127.0.0.1 with its files under the
    test's temporary folder, stopped after the module (its own processes only)."""
    folder = tmp_path_factory.mktemp("ray")  # short: Ray's socket paths stay under 108 bytes
    token = folder / "token"  # Ray 2.5x+ wants a token: a file of our own, not ~/.ray's
    token.write_text(secrets.token_hex(32))
    saved = {key: os.environ.get(key) for key in ("RAY_AUTH_TOKEN_PATH", "RAY_ADDRESS")}
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
    os.environ.pop("RAY_ADDRESS", None)
    head = None
    try:
        head, address = start_node(folder, cpus=2)
        yield address
    finally:
        ray.shutdown()  # this process's connection
        if head is not None:
            stop_node(head)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _outcomes(rows):
    keys = ("index", "seed", "planner", "success", "reason", "plan_status", "target_port")
    return sorted(tuple(row[key] for key in keys) + (row["replans"],) for row in rows)


@pytest.mark.slow
def test_planning_on_ray_gives_the_local_outcomes_scene_by_scene(ray_cluster, tmp_path, capsys):
    command = ["bench", "planning", "--scenes", "6", "--seed", "4", "--planner", "paper"]
    command += ["--planner", "tabgrasp", "--workers", "2", "--quiet"]
    assert main([*command, "--out", str(tmp_path / "local")]) == 0
    ray_run = [*command, "--backend", "ray", "--address", ray_cluster]
    assert main([*ray_run, "--out", str(tmp_path / "ray")]) == 0
    local, remote = (read_rows(tmp_path / name / "scenes.jsonl") for name in ("local", "ray"))
    assert len(local) == 12 and _outcomes(remote) == _outcomes(local)
    run = json.loads((tmp_path / "ray" / "summary.json").read_text())["run"]
    assert run["backend"]["name"] == "ray" and run["backend"]["nodes"] == 1
    assert run["backend"]["cpus"] == 2
    local_run = json.loads((tmp_path / "local" / "summary.json").read_text())["run"]
    assert local_run["backend"] == {"name": "local"}


@pytest.mark.slow
def test_ray_tasks_stream_rows_and_record_crashed_and_hung_ones(ray_cluster, tmp_path):
    backend = Backend("ray", ray_cluster)
    path = tmp_path / "rows.jsonl"
    rows = run_jobs([(i,) for i in range(5)], with_side_result, None, 2, path, backend=backend)
    assert [r["value"] for r in rows] == list(range(5))
    assert [r["_pixels"] for r in rows] == [[i] * 3 for i in range(5)]  # side results back
    assert all("_pixels" not in r for r in read_rows(path))  # but not written
    rows = run_jobs([(i,) for i in range(5)], crash_on_three, failure_rows, 2, backend=backend)
    assert [r.get("reason") for r in rows] == [None, None, None, "crashed", None]  # tried twice
    started = time.monotonic()
    jobs = [(i,) for i in range(4)]
    rows = run_jobs(jobs, hang_on_two, failure_rows, 2, backend=backend, timeout_s=5)
    assert time.monotonic() - started < 40
    assert [r.get("reason") for r in rows] == [None, None, "timeout", None]
    with pytest.raises(RuntimeError, match="bad job"):
        run_jobs([(i,) for i in range(3)], fail_on_one, failure_rows, 2, backend=backend)


@pytest.mark.slow
def test_pulltab_data_on_ray_is_the_local_data_set(ray_cluster, tmp_path):
    """Same seed, same files, whether one local process or two Ray tasks render the scenes;
    the loader reads the shards as one set."""
    from tabgrasp.datasets import (
        PullTabDataConfig,
        PullTabDataset,
        generate_pulltab_dataset,
        read_manifest,
        read_shard,
    )

    config = PullTabDataConfig(poses_per_scene=1, shard_size=7)  # up to 18 samples a scene
    local, remote = tmp_path / "local", tmp_path / "ray"
    generate_pulltab_dataset(40, 5, local, config, progress=False)
    backend = Backend("ray", ray_cluster)
    generate_pulltab_dataset(40, 5, remote, config, progress=False, workers=2, backend=backend)
    manifest = read_manifest(local)
    assert manifest["counts"]["scenes"] >= 3  # so the two tasks render scenes side by side
    assert read_manifest(remote) == manifest
    for shard in manifest["shards"]:
        mine, theirs = read_shard(local, shard["file"]), read_shard(remote, shard["file"])
        assert all(np.array_equal(mine[name], theirs[name]) for name in mine)
    assert len(PullTabDataset(remote)) == 40


def test_bad_backends_are_refused_with_what_to_do(monkeypatch, capsys):
    with pytest.raises(ValueError, match="needs the ray backend"):
        Backend("local", "127.0.0.1:6379")
    with pytest.raises(ValueError, match="backend must be one of"):
        Backend("dask")
    assert main(["bench", "planning", "--scenes", "1", "--address", "127.0.0.1:1"]) == 2
    assert "--backend ray" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # as where Ray is not installed
    with pytest.raises(ValueError, match=r"pip install tabgrasp\[cluster\]"):
        run_jobs([(1,)], with_side_result, None, backend="ray")
