"""The task runner of `contractile sweep` and `contractile reference build`: each item one dask task.

    todo = pending(items, is_finished, log, "cases", "finished earlier (skipped)")
    outcomes = run_tasks(client, function, todo, names, prefix="case", desc="sweep", unit="case", **kwargs)

A task writes its own files (resuming is reading them: `pending` leaves out the
items whose files say they are done). Each run's keys carry an attempt id of
their own, since the scheduler may still hold an earlier run's outcome under the
same name. A task that raises, or is lost with its workers (after dask's
`allowed-failures`), is an Outcome with its error; the others go on.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from typing import Callable

from tqdm import tqdm


@dataclass
class Outcome:
    item: object
    value: object = None  # what the task returned
    error: str | None = None  # why it has no value: it raised, or was lost


def pending(items: list, is_finished: Callable[[object], bool], log, noun: str, finished_words: str) -> list:
    """The items not finished yet, said in one line."""
    todo = [item for item in items if not is_finished(item)]
    log(f"{len(items)} {noun}: {len(items) - len(todo)} {finished_words}, {len(todo)} to run")
    return todo


def run_tasks(client, function, items: list, names: list[str], prefix: str, desc: str, unit: str,
              size: Callable[[object], int] = lambda item: 1,
              lines: Callable[[Outcome], list[str]] = lambda outcome: [], **kwargs) -> list[Outcome]:
    """function(item, **kwargs) for each item as a task on `client` (a dask Client), keyed
    PREFIX-NAME-ATTEMPT; a progress bar (on a terminal) counts size(item) units per task and
    prints lines(outcome) as each ends. Returns the outcomes in the order they ended."""
    from dask.distributed import (
        as_completed,  # the application's optional heavy dependencies, loaded when a run starts
    )

    attempt = uuid.uuid4().hex[:8]
    futures = client.map(function, items, key=[f"{prefix}-{name}-{attempt}" for name in names], **kwargs)
    item_of = {future.key: item for future, item in zip(futures, items)}
    outcomes = []
    with tqdm(total=sum(size(item) for item in items), desc=desc, unit=unit, disable=None) as bar:
        for future in as_completed(futures):
            item = item_of[future.key]
            try:
                outcome = Outcome(item, value=future.result())
            except Exception as err:  # raised in the task, or the task lost: the others go on
                outcome = Outcome(item, error=f"{type(err).__name__}: {err}")
            outcomes.append(outcome)
            for line in lines(outcome):
                bar.write(line)
            bar.update(size(item))
    return outcomes
