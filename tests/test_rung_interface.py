"""The rungs share one interface (reduced/rung.py) and write their common set-up once."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest

from contractile.law import PARAMETER_NAMES
from contractile.reduced import cap, membrane, rung, shell
from contractile.reduced.ladder import RUNGS, rung_for

RUNG_MODULES = [Path(m.__file__) for m in (cap, membrane, shell, rung)]


def shared_runs(a: list[str], b: list[str], length: int = 6) -> list[tuple[int, int]]:
    """(line in a, line in b) where `length` consecutive code lines, stripped of comments, blanks and
    imports, are the same in both."""
    def normal(lines):
        out = []
        for number, line in enumerate(lines, 1):
            code = line.split("#")[0].strip()
            if code and not re.match(r"(from \S+ )?import ", code):
                out.append((number, code))
        return out
    na, nb = normal(a), normal(b)
    index = {}
    for i in range(len(nb) - length + 1):
        index.setdefault(tuple(t for _, t in nb[i:i + length]), nb[i][0])
    return [(na[i][0], index[key]) for i in range(len(na) - length + 1)
            if (key := tuple(t for _, t in na[i:i + length])) in index]


def test_no_six_lines_repeat_among_the_rungs_set_up():
    for first, second in itertools.combinations(RUNG_MODULES, 2):
        runs = shared_runs(first.read_text().splitlines(), second.read_text().splitlines())
        assert runs == [], f"{first.name} and {second.name} share six lines at {runs[:3]}"


def test_the_repetition_check_catches_a_copied_block():
    text = Path(rung.__file__).read_text().splitlines()
    block = text[text.index("class Rung(ABC):"):text.index("class Rung(ABC):") + 12]
    assert shared_runs(block, ["x = 1", *block, "y = 2"])


@pytest.mark.parametrize("name", RUNGS)
def test_every_rung_is_a_rung_with_the_laws_parameter_count(name):
    built = rung_for(name, 4, twist=False)
    assert isinstance(built, rung.Rung)
    assert rung_for(name, 4, twist=False) is built  # one instance per layout
    assert built.expressions["p"].numel() == len(PARAMETER_NAMES)
    assert built.expressions["x"].numel() == built.layout.size
    assert built.expressions["q"].numel() == built.layout.viscous_states


def test_a_rung_without_its_functions_cannot_be_built():
    class Partial(rung.Rung):
        expressions = {}

        def output_expressions(self, e=None):
            return None

    with pytest.raises(TypeError, match="functions"):
        Partial.of(rung.RadialLayout(4, False))
