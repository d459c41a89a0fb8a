"""Decoupling in a study (``remove = true``) against the remaining part's own FRF."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from pipeline import registry
from pipeline.cli import main as grcfbs
from pipeline.compare import relative_error
from pipeline.errors import ConfigError, IllConditionedInterfaceWarning
from pipeline.io import read_frf, write_frf
from pipeline.models.lumped import LumpedBuilder, LumpedModel
from pipeline.study import run_study


ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "data" / "vpt_decoupling.toml"
LINES = 40


def chain(prefix: str, n: int, rng: np.random.Generator, *, grounded: bool) -> dict:
    """A random lumped chain ``<prefix>1 .. <prefix>n``: masses (kg), springs (N/m) and
    dampers (N s/m) between neighbours, optionally a spring and damper to ground at 1."""
    dofs = [f"{prefix}{k}" for k in range(1, n + 1)]
    links = list(zip(dofs[:-1], dofs[1:]))
    if grounded:
        links.append((dofs[0], "ground"))
    return {"masses": {d: float(rng.uniform(0.5, 5.0)) for d in dofs},
            "springs": [(a, b, float(rng.uniform(1e4, 1e5))) for a, b in links],
            "dampers": [(a, b, float(rng.uniform(5.0, 50.0))) for a, b in links]}


def lumped(parts: list[dict], merge: dict[str, str], name: str) -> LumpedModel:
    """The primal assembly of chains, each DoF in ``merge`` taking its target's label."""
    label = lambda d: merge.get(d, d)  # noqa: E731
    dofs = list(dict.fromkeys(label(d) for part in parts for d in part["masses"]))
    builder = LumpedBuilder(dofs, name=name)
    for part in parts:
        for dof, mass in part["masses"].items():
            builder.mass(label(dof), mass)
        for a, b, k in part["springs"]:
            builder.spring(label(a), None if b == "ground" else label(b), k)
        for a, b, c in part["dampers"]:
            builder.damper(label(a), None if b == "ground" else label(b), c)
    return builder.build()


def toml_value(value) -> str:
    """A TOML literal of a str, number, bool, list/tuple or dict."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {toml_value(v)}"
                                for k, v in value.items()) + " }"
    return "[" + ", ".join(toml_value(v) for v in value) + "]"


def write_study(path: Path, substructures: list[dict], interfaces, methods, reference: dict,
                extra: str = "") -> Path:
    """A study TOML with the given substructure tables."""
    lines = ['[study]', 'name = "decoupling"', '', '[frequency]', 'start_hz = 1.0',
             'stop_hz = 60.0', f'lines = {LINES}', '']
    for table in substructures:
        lines.append("[[substructures]]")
        lines += [f"{key} = {toml_value(value)}" for key, value in table.items()]
        lines.append("")
    lines += ["[coupling]", f"interfaces = {toml_value(interfaces)}",
              f"methods = {toml_value(methods)}", "", "[reference]"]
    lines += [f"{key} = {toml_value(value)}" for key, value in reference.items()]
    path.write_text("\n".join(lines) + "\n" + extra, encoding="utf-8")
    return path


@pytest.fixture(params=[0, 1, 2])
def chains(request, tmp_path):
    """A remaining chain A (a1..), a removed chain B (b1.., b1 on A's last DoF), the
    assembly's FRF file (A's DoFs and B's inner DoFs as ab2..) and A's own FRF file."""
    rng = np.random.default_rng(request.param)
    a = chain("a", int(rng.integers(2, 5)), rng, grounded=True)
    b = chain("b", int(rng.integers(2, 5)), rng, grounded=bool(request.param % 2))
    tip = list(a["masses"])[-1]
    merge = {d: ("ab" + d[1:] if d != "b1" else tip) for d in b["masses"]}
    frequency = np.linspace(1.0, 60.0, LINES)
    write_frf(lumped([a, b], merge, "assembly").frf(frequency), tmp_path / "assembly.parquet")
    remaining = lumped([a], {}, "remaining").frf(frequency)
    write_frf(remaining, tmp_path / "remaining.parquet")
    removed = {"name": "B", "model": "lumped", "remove": True, **b}
    return {"a": a, "b": b, "tip": tip, "removed": removed, "remaining": remaining,
            "frequency": frequency, "dir": tmp_path}


def test_decoupling_a_chain_from_its_measured_assembly_recovers_the_other(chains):
    path = write_study(chains["dir"] / "study.toml",
                       [{"name": "assembly", "file": "assembly.parquet"}, chains["removed"]],
                       [[chains["tip"], "b1"]], list(registry.coupling_method_names()),
                       {"file": "remaining.parquet"})
    result = run_study(path)
    truth = chains["remaining"]
    for method, coupled in result.coupled.items():
        assert set(truth.outputs) <= set(coupled.outputs)
        assert relative_error(coupled, truth).max() < 1e-10, method
    assert not any(d.startswith("b") for d in result.plan.dofs)
