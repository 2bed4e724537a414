"""contractile.app.tasks: the one task runner of sweeps and reference builds."""

from __future__ import annotations

import pytest

from contractile.app import tasks


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    import dask
    from dask.distributed import Client

    with dask.config.set({"temporary-directory": str(tmp_path_factory.mktemp("dask"))}):  # not dask-scratch-space in TMPDIR
        client = Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None)
    with client:
        yield client


def _square_or_fail(item: int, offset: int = 0) -> int:
    if item < 0:
        raise ValueError(f"negative item {item}")
    return item * item + offset


def test_every_item_runs_once_and_a_failing_one_is_reported_not_raised(client):
    items = [1, 2, -3, 4]
    outcomes = tasks.run_tasks(client, _square_or_fail, items, [str(i) for i in items], "test", "test", "item", offset=1)
    assert sorted(o.item for o in outcomes) == sorted(items)
    values = {o.item: o.value for o in outcomes if o.error is None}
    assert values == {1: 2, 2: 5, 4: 17}
    failed = [o for o in outcomes if o.error is not None]
    assert [o.item for o in failed] == [-3] and failed[0].error == "ValueError: negative item -3" and failed[0].value is None


def test_a_second_run_of_the_same_names_runs_again(client):
    """The attempt id: the scheduler must not hand back an earlier run's outcome under the same key."""
    first = tasks.run_tasks(client, _square_or_fail, [3], ["same"], "test", "test", "item", offset=0)
    second = tasks.run_tasks(client, _square_or_fail, [3], ["same"], "test", "test", "item", offset=10)
    assert first[0].value == 9 and second[0].value == 19


def test_each_outcome_prints_its_lines(client, capsys):
    outcomes = tasks.run_tasks(client, sum, [[1, 2], [3]], ["a", "b"], "test", "test", "case",
                               size=len, lines=lambda o: [f"batch {o.item} gave {o.value}"])
    assert sorted(o.value for o in outcomes) == [3, 3]
    printed = capsys.readouterr().out
    assert "batch [1, 2] gave 3" in printed and "batch [3] gave 3" in printed


def test_pending_leaves_out_the_finished_and_says_how_many(tmp_path):
    lines = []
    todo = tasks.pending(list(range(5)), lambda item: item % 2 == 0, lines.append, "cases", "finished earlier (skipped)")
    assert todo == [1, 3] and lines == ["5 cases: 3 finished earlier (skipped), 2 to run"]
