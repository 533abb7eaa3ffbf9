"""The Ray backend on a real two-node Ray cluster on this machine, bound to 127.0.0.1.

Skipped when Ray is not installed, unless EXOCTL_REQUIRE_RAY is set (CI sets it, as
EXOCTL_REQUIRE_OPENSIM for OpenSim): there a missing Ray fails the test.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import exoctl

pytest.importorskip("pyarrow")

# The cluster lives on 127.0.0.1 only; Ray keeps loopback addresses with this switch
# (exoctl.study.runner sets it too when it starts or joins a loopback Ray).
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

if os.environ.get("EXOCTL_REQUIRE_RAY"):
    import ray
    from ray.cluster_utils import Cluster
else:
    ray = pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

STUDY = """
    base = "paper"
    [study]
    name = "ray"
    seed = 9
    samples = 20
    chunk_size = 5
    [[factors]]
    field = "controller"
    choice = ["csmc", "afoftsmc"]
    [[factors]]
    field = "true_leg.scale.mass"
    uniform = [0.8, 1.2]
    [[factors]]
    field = "duration"
    grid = [1.0]
"""


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """Two Ray nodes (one CPU each) on 127.0.0.1; only these processes are stopped."""
    local = {"node_ip_address": "127.0.0.1", "num_cpus": 1}
    c = Cluster(initialize_head=True, head_node_args={**local, "include_dashboard": False})
    try:
        c.add_node(**local)
        c.wait_for_nodes()
        yield c
    finally:
        if ray.is_initialized():
            ray.shutdown()
        c.shutdown()


def _bytes(table: Any) -> bytes:
    import pyarrow as pa

    sink = pa.BufferOutputStream()
    t = table.drop(["wall_time"]).replace_schema_metadata(None)
    with pa.ipc.new_stream(sink, t.schema) as w:
        w.write_table(t)
    return sink.getvalue().to_pybytes()


def test_ray_two_node_table_equals_local(cluster: Any, tmp_path: Path) -> None:
    path = tmp_path / "ray.toml"
    path.write_text(textwrap.dedent(STUDY), encoding="utf-8")
    on_ray = exoctl.run_study(path, tmp_path / "ray", backend="ray", address=cluster.address)
    assert not ray.is_initialized()  # the driver's connection was closed; the cluster runs on
    assert on_ray.computed == 40
    assert len(on_ray.nodes) == 2, on_ray.nodes  # both nodes ran chunks
    node_ids = {n["NodeID"] for n in _alive(cluster)}
    assert set(on_ray.nodes) == node_ids
    local = exoctl.run_study(path, tmp_path / "local")
    assert _bytes(on_ray.table) == _bytes(local.table)


def test_opensim_study_runs_in_parallel_on_both_nodes(cluster: Any, tmp_path: Path) -> None:
    # A Python plant's runs go through _core.summarize in each worker process, one model
    # per process; the table is the local backend's.
    if os.environ.get("EXOCTL_REQUIRE_OPENSIM"):
        import opensim  # noqa: F401
    else:
        pytest.importorskip("opensim")
    path = tmp_path / "osim.toml"
    text = textwrap.dedent(STUDY).replace("samples = 20", "samples = 2")
    text = text.replace("chunk_size = 5", "chunk_size = 1").replace("grid = [1.0]", "grid = [0.05]")
    text += '[[factors]]\nfield = "plant"\nchoice = ["opensim-leg"]\n'
    path.write_text(text, encoding="utf-8")
    on_ray = exoctl.run_study(path, tmp_path / "ray", backend="ray", address=cluster.address)
    assert on_ray.computed == 4
    assert len(on_ray.nodes) == 2, on_ray.nodes
    assert set(on_ray.table.column("outcome").to_pylist()) == {"ok"}
    local = exoctl.run_study(path, tmp_path / "local")
    assert _bytes(on_ray.table) == _bytes(local.table)


def test_ray_without_address_starts_and_stops_its_own_local_ray(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    text = textwrap.dedent(STUDY).replace("samples = 20", "samples = 2")
    path.write_text(text, encoding="utf-8")
    res = exoctl.run_study(path, tmp_path / "o", backend="ray")
    assert res.computed == 4 and len(res.nodes) == 1
    assert not ray.is_initialized()
    local = exoctl.run_study(path, tmp_path / "local")
    assert _bytes(res.table) == _bytes(local.table)


def test_ray_backend_refuses_address_on_local(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(textwrap.dedent(STUDY), encoding="utf-8")
    with pytest.raises(exoctl.ConfigError, match="--address is for the ray backend"):
        exoctl.run_study(path, tmp_path / "o", address="127.0.0.1:1")


def _alive(cluster: Any) -> list[dict[str, Any]]:
    ray.init(address=cluster.address, log_to_driver=False)
    try:
        return [n for n in ray.nodes() if n["Alive"]]
    finally:
        ray.shutdown()
