"""The one executor: task order, progress, errors named by task, on every scheduler."""

from __future__ import annotations

import operator

import pytest

from lugretool.errors import LugretoolError, UsageError
from lugretool.executor import TaskError, available_cores, check_scheduler, executor
from lugretool.params import preset


@pytest.fixture(scope="module")
def cluster():
    """The local scheduler: a real two-process Dask cluster, started here."""
    with executor("local", workers=2) as ex:
        yield ex


@pytest.mark.parametrize(
    "scheduler, workers, expected",
    [
        ("threads", None, "must be serial, local or a Dask address"),
        ("tcp://", None, "needs a host and port"),
        ("local", 0, "workers 0 must be an integer >= 1"),
        ("local", True, "workers True must be an integer >= 1"),
        ("tcp://127.0.0.1:8786", 2, "workers cannot be set for an existing cluster"),
        ("serial", 2, "workers cannot be set for the serial scheduler"),
    ],
)
def test_bad_scheduler_settings_are_usage_errors(scheduler, workers, expected):
    with pytest.raises(UsageError, match=expected):
        check_scheduler(scheduler, workers)
    with pytest.raises(UsageError, match=expected), executor(scheduler, workers):
        pass


def test_available_cores_is_positive():
    assert available_cores() >= 1


def test_serial_map_keeps_order_and_reports_progress():
    done = []
    with executor("serial") as ex:
        assert ex.workers == 1
        assert ex.map(operator.neg, [3, 1, 2], progress=done.append) == [-3, -1, -2]
    assert done == [1, 1, 1]


def test_serial_task_error_names_the_task_and_keeps_the_exit_code():
    with executor("serial") as ex, pytest.raises(TaskError) as info:
        ex.map(preset, ["sobczyk2016", "nope"], names=["first", "second"])
    assert str(info.value).startswith("second: unknown preset 'nope'")
    assert info.value.exit_code == UsageError.exit_code == 2
    assert isinstance(info.value, LugretoolError)


def test_serial_bug_in_a_task_is_a_task_error_with_its_cause():
    with executor("serial") as ex, pytest.raises(TaskError, match=r"task 1 failed: TypeError") as info:
        ex.map(operator.neg, [1, "a"])
    assert isinstance(info.value.__cause__, TypeError)


def test_names_must_match_tasks():
    with executor("serial") as ex, pytest.raises(ValueError, match="2 names for 1 tasks"):
        ex.map(operator.neg, [1], names=["a", "b"])


def test_cluster_map_keeps_order_whatever_finishes_first(cluster):
    done = []
    with executor(cluster.address) as ex:
        assert ex.workers == 2
        # more tasks than workers, finishing in whatever order: results come back in task order
        assert ex.map(operator.neg, list(range(20)), progress=done.append) == [-i for i in range(20)]
    assert sum(done) == 20 and min(done) >= 1  # completed tasks, counted batch by batch


def test_cluster_task_error_names_the_task(cluster):
    with executor(cluster.address) as ex, pytest.raises(TaskError) as info:
        ex.map(preset, ["sobczyk2016", "nope", "sobczyk2016"], names=["a", "b", "c"])
    assert str(info.value).startswith("b: unknown preset 'nope'")
    assert info.value.exit_code == 2


def test_the_local_scheduler_starts_a_cluster_of_the_requested_size(cluster):
    assert (cluster.scheduler, cluster.workers) == ("local", 2)
    assert cluster.address.startswith("tcp://127.0.0.1:")
    assert cluster.map(abs, [-2, 3, -4]) == [2, 3, 4]


def test_unreachable_cluster_is_an_error_naming_the_address():
    # port 1 is reserved (tcpmux) and not served on test machines: the connection is refused
    with pytest.raises(LugretoolError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:1"):
        with executor("tcp://127.0.0.1:1", connect_timeout=1.0):
            pass
