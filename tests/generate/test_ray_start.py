"""A local Ray node that fails to start under load is started again (backends.start_ray)."""

from __future__ import annotations

import pytest

from eventkubric.errors import DatasetError
from eventkubric.generate.backends import RAY_START_TRIES, start_ray

TIMEOUT = ("The current node timed out during startup. This could happen because some of the raylet failed "
           "to startup or the GCS has become overloaded.")  # Ray's own message when its 30 s wait runs out


def failing_first(ray, failures: int):
    """ray.init that fails like an overloaded machine's first `failures` starts, then starts for real."""
    real, calls = ray.init, []

    def init(**kwargs):
        calls.append(kwargs)
        if len(calls) <= failures:
            raise Exception(TIMEOUT)
        return real(**kwargs)
    return init, calls


@pytest.mark.ray
def test_a_local_node_that_times_out_is_started_again(monkeypatch):
    ray = pytest.importorskip("ray")
    init, calls = failing_first(ray, 1)
    monkeypatch.setattr(ray, "init", init)
    try:
        start_ray(ray, None)
        assert ray.is_initialized() and len(calls) == 2
        assert ray.get(ray.remote(lambda: 41 + 1).remote()) == 42
    finally:
        ray.shutdown()


def test_a_node_that_never_starts_is_one_clear_error(monkeypatch):
    ray = pytest.importorskip("ray")
    init, calls = failing_first(ray, RAY_START_TRIES)
    monkeypatch.setattr(ray, "init", init)
    with pytest.raises(DatasetError, match="Ray did not start") as info:
        start_ray(ray, None)
    assert len(calls) == RAY_START_TRIES and "\n" not in str(info.value)
    assert not ray.is_initialized()


def test_a_cluster_address_is_not_retried(monkeypatch):
    ray = pytest.importorskip("ray")
    init, calls = failing_first(ray, 1)
    monkeypatch.setattr(ray, "init", init)
    with pytest.raises(DatasetError, match="--ray-address"):
        start_ray(ray, "10.0.0.1:6379")
    assert len(calls) == 1
