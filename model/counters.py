"""What a run counts about the world's truth, beyond the authors' counters.

Plain loops over sequences of integers, so that the model-driven simulator runs this
on lists and the compiled engine compiles this very function (as it does
:func:`mrtm.model.connectivity.linked`).
"""

from __future__ import annotations

from collections.abc import Sequence

from .receipt import TaskType

_PICK = int(TaskType.GO_TO_PICK)


def surplus_pickers(tasks: Sequence[int], prevs: Sequence[int]) -> int:
    """How many robots are going to pick a treasure that a robot of lower id is going
    to pick too: ``tasks[i]`` and ``prevs[i]`` are robot ``i``'s own task and previous
    location (a GO_TO_PICK receipt's treasure), the truth rather than a belief.

    Summed over a run's iterations this is the ``double`` metric: the robot-iterations
    spent on a double pick, which the closest-robot rule exists to prevent.

    Examples
    --------
    >>> pick = int(TaskType.GO_TO_PICK)
    >>> surplus_pickers([pick, pick, pick, 0], [0, 0, 1, 0])
    1
    >>> surplus_pickers([pick, pick, pick], [2, 2, 2])
    2
    """
    count = 0
    for i in range(len(tasks)):
        if tasks[i] == _PICK:
            for j in range(i):
                if tasks[j] == _PICK and prevs[j] == prevs[i]:
                    count += 1
                    break
    return count
