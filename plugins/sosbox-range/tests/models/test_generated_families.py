"""The pre-generated family tables: sympy's derivation entry by entry, and no sympy to use them."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from template_checks import assert_same_template

from sosbox.symbolic.pregenerate import constraint_tables
from sosbox_range.io.measurements import plaza1
from sosbox_range.models import generate
from sosbox_range.models.families import FAMILY_NAMES, build_family
from sosbox_range.models.generated_families import FAMILIES
from sosbox_range.models.registry import owner_of

HEAVY = ("sympy", "scipy", "matplotlib", "tqdm", "clarabel", "scs", "cvxpy")


def test_every_family_has_tables() -> None:
    assert set(FAMILIES) == set(FAMILY_NAMES)


@pytest.mark.parametrize("name", FAMILY_NAMES)
def test_tables_are_those_of_the_sympy_declaration(name: str) -> None:
    """The same terms per entry as sympy derives now (in any order): regenerate if not."""
    model, dim = owner_of(name)
    family = model.declare(dim)
    tables = FAMILIES[name]
    hint = "stale tables: run python -m sosbox_range.models.generate"
    assert tables["variables"] == tuple(map(str, family.variables)), hint
    assert tables["parameters"] == tuple(map(str, family.parameters)), hint
    derived = constraint_tables(family)
    assert len(tables["constraints"]) == len(derived), hint
    for (kind, entries), (kind_now, entries_now) in zip(
        tables["constraints"], derived, strict=True
    ):
        assert kind == kind_now, hint
        assert [Counter(e) for e in entries] == [Counter(e) for e in entries_now], hint


@pytest.mark.parametrize("name", FAMILY_NAMES)
def test_template_matches_the_sympy_derivation_entry_by_entry(name: str) -> None:
    model, dim = owner_of(name)
    template = build_family(name)
    assert template is model.template(dim)
    rng = np.random.default_rng(sum(map(ord, name)))
    assert_same_template(template, model.declare(dim).template, rng)


def test_the_generator_writes_the_committed_module(tmp_path: Path) -> None:
    """``python -m sosbox_range.models.generate`` writes tables equal to the committed ones."""
    namespace: dict[str, object] = {}
    exec(compile(generate.source(), "generated", "exec"), namespace)
    fresh = namespace["FAMILIES"]
    assert isinstance(fresh, dict) and set(fresh) == set(FAMILIES)
    for name, tables in FAMILIES.items():
        now = fresh[name]
        assert (now["variables"], now["parameters"]) == (tables["variables"], tables["parameters"])
        for (kind, entries), (kind_now, entries_now) in zip(
            tables["constraints"], now["constraints"], strict=True
        ):
            assert kind == kind_now
            assert [Counter(e) for e in entries] == [Counter(e) for e in entries_now]


def test_families_and_sosbox_map_need_no_sympy() -> None:
    """Every family built and ``sosbox map`` run (bounded and scale models): no sympy loaded."""
    d = plaza1()
    code = (
        "import sys, tempfile, os\n"
        "from sosbox.cli.main import main\n"
        "from sosbox_range.models.families import FAMILY_NAMES, build_family\n"
        "for name in FAMILY_NAMES:\n"
        "    build_family(name)\n"
        "out = os.path.join(tempfile.mkdtemp(), 'o.json')\n"
        f"flags = ['map', {str(d.ranges)!r}, '--beacon', '0', '--quiet', '-o', out,\n"
        "         '--min-size', '10', '--outliers', '0.1']\n"
        "assert main([*flags, '--error-bound', '4']) == 0\n"
        "assert main([*flags, '--model', 'scale', '--error-bound', '1']) == 0\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_jobs_workers_inherit_the_template_built_once(tmp_path: Path) -> None:
    """``sosbox map --jobs 2``: the template is built once, in the parent, before any worker."""
    d = plaza1()
    log = tmp_path / "builds.txt"
    code = (
        "import os, sys\n"
        "import sosbox.core.polynomial as poly\n"
        "from sosbox.cli.main import main\n"
        "real = poly.polynomial_family\n"
        "def logged(*args, **kwargs):\n"
        f"    with open({str(log)!r}, 'a') as fh:\n"
        "        fh.write(f'{os.getpid()}\\n')\n"
        "    return real(*args, **kwargs)\n"
        "poly.polynomial_family = logged\n"
        f"flags = ['map', {str(d.ranges)!r}, '--quiet', '--jobs', '2', '--error-bound', '4',\n"
        f"         '--min-size', '10', '-o', {str(tmp_path / 'o.json')!r}]\n"
        "assert main(flags) == 0\n"
        "print(os.getpid())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert log.read_text().split() == [out.stdout.split()[-1]]
