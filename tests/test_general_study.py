"""Studies of any structure, written from the README's keys: random lumped chains as
``lumped``, ``matrices`` (.npz, .mtx) and ``modal`` modules, the same FRFs from files,
measured and assembled references, and every new key's validation."""

from __future__ import annotations

import json
import string
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.io
import scipy.linalg
import scipy.sparse

from pipeline import run_study
from pipeline.cli import main
from pipeline.frf import FRF
from pipeline.io import write_frf
from pipeline.synth import export_name, export_text
from tests.conftest import DATA

SEEDS = [3, 11, 29]


@dataclass
class Chain:
    """A random lumped chain: substructures of point masses joined by springs and dampers.

    ``parts[i]`` is (labels, masses, springs, dampers, (alpha, beta)); consecutive
    substructures meet at (last label of one, first label of the next).
    """

    parts: list[
        tuple[
            list[str],
            list[float],
            list[tuple[str, str, float]],
            list[tuple[str, str, float]],
            tuple[float, float],
        ]
    ]
    axis: np.ndarray

    @property
    def interfaces(self) -> list[tuple[str, str]]:
        return [(a[0][-1], b[0][0]) for a, b in zip(self.parts, self.parts[1:])]

    def matrices(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M, C, K of substructure i, assembled here (independently of the pipeline)."""
        labels, masses, springs, dampers, (alpha, beta) = self.parts[i]
        row = {label: n for n, label in enumerate(labels)}
        m, c, k = np.diag(masses), np.zeros((len(labels),) * 2), np.zeros((len(labels),) * 2)
        for target, elements in ((k, springs), (c, dampers)):
            for a, b, value in elements:
                for p, q, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
                    if "ground" not in (p, q):
                        target[row[p], row[q]] += sign * value
        return m, c + alpha * m + beta * k, k

    def truth(self) -> FRF:
        """The assembled receptance by a dense solve, second labels of pairs merged."""
        kept = {b: a for a, b in self.interfaces}
        dofs = [d for labels, *_ in self.parts for d in labels if d not in kept]
        row = {d: n for n, d in enumerate(dofs)}
        big = [np.zeros((len(dofs),) * 2) for _ in range(3)]
        for i, (labels, *_) in enumerate(self.parts):
            index = [row[kept.get(d, d)] for d in labels]
            for total, block in zip(big, self.matrices(i)):
                total[np.ix_(index, index)] += block
        m, c, k = big
        omega = 2 * np.pi * self.axis[:, None, None]
        values = np.linalg.inv(k + 1j * omega * c - omega**2 * m)
        return FRF(self.axis, values, tuple(dofs), tuple(dofs))


def random_chain(seed: int, *, modal: bool = False) -> Chain:
    """2-4 substructures of 2-4 DoFs with random names; free-free but the last."""
    rng = np.random.default_rng(seed)
    names = rng.choice(list(string.ascii_lowercase), size=(16, 4))
    labels = iter(dict.fromkeys("".join(n) + str(i) for i, n in enumerate(names)))
    parts = []
    n_parts = int(rng.integers(2, 5))
    for i in range(n_parts):
        dofs = [next(labels) for _ in range(int(rng.integers(2, 5)))]
        masses = list(rng.uniform(0.5, 3.0, len(dofs)))
        springs = [(a, b, float(rng.uniform(1e3, 1e4))) for a, b in zip(dofs, dofs[1:])]
        dampers = [] if modal else [(dofs[0], dofs[-1], float(rng.uniform(0.5, 3.0)))]
        if i == n_parts - 1:
            springs.append((dofs[-1], "ground", float(rng.uniform(1e3, 1e4))))
        damping = (0.0 if modal else float(rng.uniform(0.1, 0.5)), float(rng.uniform(1e-5, 1e-4)))
        parts.append((dofs, masses, springs, dampers, damping))
    return Chain(parts, np.linspace(0.5, 30.25, 120))  # 0.25 Hz steps: exact in a UFF header


def _list(items: list) -> str:
    return json.dumps(items)


def _head(chain: Chain) -> str:
    return (
        f'[study]\nname = "random"\n\n[frequency]\nstart_hz = {chain.axis[0]}\n'
        f"stop_hz = {chain.axis[-1]}\nlines = {chain.axis.size}\n\n"
    )


def _tail(chain: Chain, reference: str | None = 'model = "assembled"') -> str:
    text = (
        f"[coupling]\ninterfaces = {_list([list(p) for p in chain.interfaces])}\n"
        'methods = ["lm-fbs", "jetmundsen"]\n'
    )
    return text + (f"\n[reference]\n{reference}\n" if reference else "")


def lumped_entry(chain: Chain, i: int) -> str:
    labels, masses, springs, dampers, (alpha, beta) = chain.parts[i]
    table = ", ".join(f"{d} = {float(m)!r}" for d, m in zip(labels, masses))
    return (
        f'[[substructures]]\nname = "S{i}"\nmodel = "lumped"\nmasses = {{ {table} }}\n'
        f"springs = {_list([list(s) for s in springs])}\n"
        f"dampers = {_list([list(d) for d in dampers])}\nrayleigh = [{alpha!r}, {beta!r}]\n\n"
    )


def matrix_entry(chain: Chain, i: int, folder: Path, suffix: str, modes: int = 0) -> str:
    m, c, k = chain.matrices(i)
    labels = chain.parts[i][0]
    if suffix == ".npz":
        np.savez(folder / f"S{i}.npz", M=m, K=k, C=c, dofs=np.array(labels))
        source, dofs = f'"S{i}.npz"', ""
    else:
        for name, matrix in (("M", m), ("K", k), ("C", c)):
            scipy.io.mmwrite(folder / f"S{i}_{name}.mtx", scipy.sparse.coo_matrix(matrix))
        source = f'{{ M = "S{i}_M.mtx", K = "S{i}_K.mtx", C = "S{i}_C.mtx" }}'
        dofs = f"dofs = {_list(labels)}\n"
    return (
        f'[[substructures]]\nname = "S{i}"\nmodel = "matrices"\nmatrices = {source}\n'
        f"{dofs}modes = {modes}\n\n"
    )


def modal_entry(chain: Chain, i: int, keep: int | None = None) -> str:
    """Complete (or the lowest ``keep``) modes of substructure i; Rayleigh damping is
    diagonal in them (alpha = 0, so rigid-body modes stay undamped)."""
    m, _, k = chain.matrices(i)
    beta = chain.parts[i][4][1]
    eigenvalues, shapes = scipy.linalg.eigh(k, m)
    omega = np.sqrt(np.clip(eigenvalues, 0.0, None))[:keep]
    shapes = shapes[:, :keep]
    table = ", ".join(f"{d} = {_list(shapes[n].tolist())}" for n, d in enumerate(chain.parts[i][0]))
    return (
        f'[[substructures]]\nname = "S{i}"\nmodel = "modal"\n'
        f"frequencies_hz = {_list((omega / (2 * np.pi)).tolist())}\n"
        f"damping_ratios = {_list((beta * omega / 2).tolist())}\n"
        f"shapes = {{ {table} }}\n\n"
    )


def write(folder: Path, text: str) -> Path:
    path = folder / "study.toml"
    path.write_text(text, encoding="utf-8")
    return path


def parquet_frf(out: Path, method: str) -> FRF:
    table = pd.read_parquet(out / "frf.parquet")
    rows = table[table["method"] == method]
    frequency = np.unique(rows["frequency_hz"].to_numpy())
    outputs = tuple(dict.fromkeys(rows["output"]))
    inputs = tuple(dict.fromkeys(rows["input"]))
    values = np.empty((frequency.size, len(outputs), len(inputs)), dtype=complex)
    line = np.searchsorted(frequency, rows["frequency_hz"].to_numpy())
    o = rows["output"].map({d: n for n, d in enumerate(outputs)}).to_numpy()
    i = rows["input"].map({d: n for n, d in enumerate(inputs)}).to_numpy()
    values[line, o, i] = rows["real"].to_numpy() + 1j * rows["imag"].to_numpy()
    return FRF(frequency, values, outputs, inputs)


def error_to(frf: FRF, truth: FRF) -> float:
    values = frf.select(truth.outputs, truth.inputs).values
    return float((np.abs(values - truth.values) / np.abs(truth.values).max(axis=0)).max())


# ------------------------------------------------------------ analytic modules
@pytest.mark.parametrize("seed", SEEDS)
def test_lumped_chain_couples_to_the_assembly(tmp_path: Path, seed: int) -> None:
    chain = random_chain(seed)
    text = _head(chain) + "".join(lumped_entry(chain, i) for i in range(len(chain.parts)))
    out = tmp_path / "out"
    result = run_study(write(tmp_path, text + _tail(chain)), out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"] == "direct"
    for method in ("lm-fbs", "jetmundsen", "determinant"):
        assert summary["max_relative_error"][method] < 1e-10, method
    truth = chain.truth()
    assert error_to(parquet_frf(out, "direct"), truth) < 1e-10
    assert error_to(result.coupled["lm-fbs"], truth) < 1e-10


@pytest.mark.parametrize("suffix", [".npz", ".mtx"])
@pytest.mark.parametrize("seed", SEEDS[:2])
def test_matrix_modules_couple_to_the_assembly(tmp_path: Path, seed: int, suffix: str) -> None:
    chain = random_chain(seed)
    entries = "".join(matrix_entry(chain, i, tmp_path, suffix) for i in range(len(chain.parts)))
    result = run_study(write(tmp_path, _head(chain) + entries + _tail(chain)))
    assert result.plan.reference == "direct"
    for method in ("lm-fbs", "jetmundsen"):
        assert float(result.errors[method].max()) < 1e-10
        assert error_to(result.coupled[method], chain.truth()) < 1e-10


def test_modal_synthesis_is_stated_and_its_truncation_measured(tmp_path: Path) -> None:
    chain = random_chain(SEEDS[0])
    n = len(chain.parts[0][0])
    entries = matrix_entry(chain, 0, tmp_path, ".npz", modes=n - 1) + "".join(
        lumped_entry(chain, i) for i in range(1, len(chain.parts))
    )
    out = tmp_path / "out"
    result = run_study(write(tmp_path, _head(chain) + entries + _tail(chain)), out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["modal_synthesis"] == {"S0": {"modes": n - 1, "dofs": n}}
    error = summary["max_relative_error"]["lm-fbs"]
    assert error == pytest.approx(error_to(result.coupled["lm-fbs"], chain.truth()), rel=1e-6)
    assert error > 1e-6  # the truncated mode is missing from the coupled result
    assert (
        f"modal synthesis of the lowest {n - 1} of {n} modes" in (out / "report.html").read_text()
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_modal_modules_couple_to_their_assembly(tmp_path: Path, seed: int) -> None:
    chain = random_chain(seed, modal=True)
    complete = "".join(modal_entry(chain, i) for i in range(len(chain.parts)))
    result = run_study(write(tmp_path, _head(chain) + complete + _tail(chain)))
    assert float(result.errors["lm-fbs"].max()) < 1e-10
    assert error_to(result.coupled["lm-fbs"], chain.truth()) < 1e-8  # = the lumped chain
    sizes = [len(p[0]) for p in chain.parts]
    truncated = "".join(modal_entry(chain, i, keep=n - 1) for i, n in enumerate(sizes))
    result = run_study(write(tmp_path, _head(chain) + truncated + _tail(chain)))
    assert float(result.errors["lm-fbs"].max()) < 1e-10  # the modal models' own assembly
    assert error_to(result.coupled["lm-fbs"], chain.truth()) > 1e-6


def test_modes_from_a_csv_table(tmp_path: Path) -> None:
    chain = random_chain(SEEDS[1], modal=True)
    m, _, k = chain.matrices(0)
    eigenvalues, shapes = scipy.linalg.eigh(k, m)
    omega = np.sqrt(np.clip(eigenvalues, 0.0, None))
    table = pd.DataFrame(
        {
            "frequency_hz": omega / (2 * np.pi),
            "damping_ratio": chain.parts[0][4][1] * omega / 2,
            **{d: shapes[n] for n, d in enumerate(chain.parts[0][0])},
        }
    )
    table.to_csv(tmp_path / "modes.csv", index=False, float_format="%.17g")
    entries = (
        '[[substructures]]\nname = "S0"\nmodel = "modal"\nmodes_file = "modes.csv"\n\n'
        + "".join(modal_entry(chain, i) for i in range(1, len(chain.parts)))
    )
    result = run_study(write(tmp_path, _head(chain) + entries + _tail(chain)))
    assert error_to(result.coupled["lm-fbs"], chain.truth()) < 1e-8
    assert tmp_path / "modes.csv" in result.plan.input_files  # hashed in summary.json


# ------------------------------------------------------------------- files
def files_study(chain: Chain, folder: Path, reference: str | None) -> Path:
    """Substructure 0 as text exports (files + read), the others as UFF; no [frequency]."""
    frfs = [
        FRF(chain.axis, np.linalg.inv(_dynamic(chain, i)), tuple(labels), tuple(labels)).to_kind(
            "accelerance"
        )
        for i, (labels, *_) in enumerate(chain.parts)
    ]
    first = frfs[0]
    table = "".join(
        f'"{export_name("S0", o, i)}" = ["{o}", "{i}"]\n'
        for o in first.outputs
        for i in first.inputs
    )
    for o in first.outputs:
        for i in first.inputs:
            (folder / export_name("S0", o, i)).write_bytes(export_text(first, o, i))
    text = (
        '[study]\nname = "from_files"\n\n[[substructures]]\nname = "S0"\n'
        'read = { delimiter = "\\t", encoding = "latin-1", skiprows = 9, header = false, '
        'kind = "accelerance", units = "g/N" }\n\n[substructures.files]\n' + table + "\n"
    )
    nodes = rig_labels(chain)
    for n, frf in enumerate(frfs[1:], start=1):
        write_frf(frf.relabel(nodes), folder / f"S{n}.uff")  # UFF labels are node:dir
        back = ", ".join(f'"{nodes[d]}" = "{d}"' for d in frf.outputs)
        text += f'[[substructures]]\nname = "S{n}"\nfile = "S{n}.uff"\nrename = {{ {back} }}\n\n'
    if reference is not None and reference.endswith('.uff"'):
        back = ", ".join(f'"{nodes[d]}" = "{d}"' for d in chain.truth().outputs)
        reference += f"\nrename = {{ {back} }}"
    return write(folder, text + _tail(chain, reference))


def rig_labels(chain: Chain) -> dict[str, str]:
    """A node:dir label for every DoF of the chain (UFF stores nodes and directions)."""
    labels = [d for part in chain.parts for d in part[0]]
    return {d: f"{n + 1}:+Z" for n, d in enumerate(labels)}


def _dynamic(chain: Chain, i: int) -> np.ndarray:
    m, c, k = chain.matrices(i)
    omega = 2 * np.pi * chain.axis[:, None, None]
    return k + 1j * omega * c - omega**2 * m


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_the_same_frfs_from_files_couple_the_same(tmp_path: Path, seed: int) -> None:
    chain = random_chain(seed)
    truth = chain.truth()
    write_frf(truth.to_kind("accelerance").relabel(rig_labels(chain)), tmp_path / "assembly.uff")
    out = tmp_path / "out"
    result = run_study(files_study(chain, tmp_path, 'file = "assembly.uff"'), out)
    assert np.array_equal(result.plan.frequency, chain.axis)  # no [frequency]: the files'
    assert error_to(result.coupled["lm-fbs"], truth) < 1e-10
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"] == "measured"
    measured = parquet_frf(out, "measured")
    for method in ("lm-fbs", "jetmundsen"):
        recomputed = error_to(parquet_frf(out, method), measured)
        assert summary["max_relative_error"][method] == pytest.approx(recomputed, rel=1e-9)
        assert recomputed < 1e-10


def test_errors_are_against_the_measured_file(tmp_path: Path) -> None:
    chain = random_chain(SEEDS[0])
    truth = chain.truth()
    rng = np.random.default_rng(5)
    noisy = truth.with_values(truth.values * (1 + 0.01 * rng.standard_normal(truth.shape)))
    write_frf(noisy, tmp_path / "assembly.parquet")
    out = tmp_path / "out"
    run_study(files_study(chain, tmp_path, 'file = "assembly.parquet"'), out)
    summary = json.loads((out / "summary.json").read_text())
    error = error_to(parquet_frf(out, "lm-fbs"), noisy)
    assert summary["max_relative_error"]["lm-fbs"] == pytest.approx(error, rel=1e-9)
    assert 1e-3 < error < 0.1


def test_no_reference_compares_the_methods(tmp_path: Path) -> None:
    chain = random_chain(SEEDS[2])
    out = tmp_path / "out"
    result = run_study(files_study(chain, tmp_path, None), out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"] is None and summary["max_relative_error"] == {}
    difference = error_to(result.coupled["jetmundsen"], result.coupled["lm-fbs"])
    assert summary["max_relative_difference"]["jetmundsen"] == pytest.approx(difference)
    assert set(pd.read_parquet(out / "frf.parquet")["method"]) == {"lm-fbs", "jetmundsen"}
    assert "Nothing validates these results" in (out / "report.html").read_text()


# -------------------------------------------------------------- validation
BASE = """[study]
name = "bad"

[frequency]
start_hz = 0.5
stop_hz = 20.0
lines = 40

[[substructures]]
name = "A"
model = "lumped"
masses = { a0 = 1.0, a1 = 1.0 }
springs = [["a0", "a1", 100.0]]

[[substructures]]
name = "B"
file = "B.csv"

[coupling]
interfaces = [["a1", "b0"]]
"""
BAD = [
    (
        "unknown read option",
        ('file = "B.csv"', 'file = "B.csv"\nread = { delimitr = ";" }'),
        "substructures[1].read.delimitr: read_csv has no option 'delimitr'",
    ),
    (
        "read option type",
        ('file = "B.csv"', 'file = "B.csv"\nread = { skiprows = "nine" }'),
        "substructures[1].read.skiprows: expected int, got str 'nine'",
    ),
    (
        "lumped value type",
        ("a1 = 1.0 }", 'a1 = "heavy" }'),
        "substructures[0].masses.a1: expected float, got str 'heavy'",
    ),
    (
        "key of another model",
        ('model = "lumped"', 'model = "lumped"\nmodes_file = "m.csv"'),
        "substructures[0].modes_file: applies to model = 'modal', not to model = 'lumped'",
    ),
    (
        "rename unknown dof",
        ('model = "lumped"', 'model = "lumped"\nrename = { a7 = "x" }'),
        "substructures[0].rename: the module has no DoF ['a7']",
    ),
    (
        "interface dof not in a module",
        ('["a1", "b0"]', '["a1", "b9"]'),
        "coupling.interfaces[0]: unknown DoF 'b9'",
    ),
    (
        "assembled with a file",
        ("[coupling]", '[reference]\nmodel = "assembled"\n\n[coupling]'),
        "reference.model: 'assembled' needs every substructure analytic, but substructures[1]",
    ),
    (
        "measured reference methods",
        ("[coupling]", '[reference]\nfile = "B.csv"\nmethods = ["direct"]\n\n[coupling]'),
        "reference.methods: applies to reference.model",
    ),
    (
        "missing frequency",
        ("[frequency]\nstart_hz = 0.5\nstop_hz = 20.0\nlines = 40\n", ""),
        "frequency: missing; give [frequency]",
    ),
    (
        "half-car without parameters",
        (
            'model = "lumped"\nmasses = { a0 = 1.0, a1 = 1.0 }\nsprings = [["a0", "a1", 100.0]]',
            'model = "half-car-body"\nrename = { u1 = "a0", u2 = "a1" }',
        ),
        "study.parameters: missing; substructures[0] use half-car modules",
    ),
    (
        "negative spring",
        ('[["a0", "a1", 100.0]]', '[["a0", "a1", -100.0]]'),
        "substructures[0].springs[0]: need [dof, dof or 'ground', value >= 0]",
    ),
    (
        "modal shapes",
        (
            'model = "lumped"\nmasses = { a0 = 1.0, a1 = 1.0 }\nsprings = [["a0", "a1", 100.0]]',
            'model = "modal"\nfrequencies_hz = [0.0, 2.0]\ndamping_ratios = [0.0, 0.01]\n'
            "shapes = { a0 = [0.7], a1 = [0.7, -0.7] }",
        ),
        "substructures[0].shapes.a0: 1 values, expected one per mode (2)",
    ),
]


def _b_file(folder: Path, axis: np.ndarray) -> None:
    frf = FRF(axis, np.ones((axis.size, 1, 1)) * 1e-3 + 0j, ("b0",), ("b0",))
    write_frf(frf, folder / "B.csv", layout="wide")


@pytest.mark.parametrize(("case", "edit", "message"), BAD, ids=[b[0] for b in BAD])
def test_bad_new_keys_exit_2_and_write_nothing(
    tmp_path: Path, capsys, case: str, edit: tuple[str, str], message: str
) -> None:
    old, new = edit
    assert old in BASE
    _b_file(tmp_path, np.linspace(0.5, 20.0, 40))
    config = write(tmp_path, BASE.replace(old, new, 1))
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_files_on_different_axes_are_refused(tmp_path: Path, capsys) -> None:
    for name, axis in (("A", np.linspace(1.0, 10.0, 10)), ("B", np.linspace(1.0, 10.0, 12))):
        frf = FRF(axis, np.ones((axis.size, 1, 1)) * 1e-3 + 0j, (name.lower(),), (name.lower(),))
        write_frf(frf, tmp_path / f"{name}.csv", layout="wide")
    config = write(
        tmp_path,
        '[study]\nname = "axes"\n\n[[substructures]]\nname = "A"\n'
        'file = "A.csv"\n\n[[substructures]]\nname = "B"\nfile = "B.csv"\n\n'
        '[coupling]\ninterfaces = [["a", "b"]]\n',
    )
    assert main(["run", str(config), "--out", str(tmp_path / "out")]) == 2
    assert (
        "substructures[1]: its axis (12 lines, 1-10 Hz) differs from substructures[0]'s "
        "(10 lines, 1-10 Hz); give [frequency] and resample = true"
    ) in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------- the CLI
def test_inspect_and_convert_take_read_options(tmp_path: Path, capsys) -> None:
    axis = np.linspace(1.0, 10.0, 10)
    frf = FRF(axis, np.full((10, 1, 1), 2e-3 + 1e-3j), ("1:+Z",), ("1:+Z",), kind="accelerance")
    path = tmp_path / "export.txt"
    path.write_bytes(export_text(frf, "1:+Z", "1:+Z"))
    assert main(["inspect", str(path)]) == 2
    assert "encoding='latin-1'" in capsys.readouterr().err
    options = [
        "--read",
        "encoding=latin-1",
        "--read",
        'delimiter="\\t"',
        "--read",
        "skiprows=9",
        "--read",
        "header=false",
        "--read",
        'dofs=[["1:+Z", "1:+Z"]]',
        "--read",
        "units=g/N",
        "--read",
        "kind=accelerance",
    ]
    assert main(["inspect", str(path), *options]) == 0
    assert "1:+Z" in capsys.readouterr().out
    assert main(["convert", str(path), str(tmp_path / "out.parquet"), *options]) == 0
    converted = pd.read_parquet(tmp_path / "out.parquet")
    assert np.allclose(converted["real"], 2e-3) and np.allclose(converted["imag"], 1e-3)
    assert main(["inspect", str(path), "--read", "bogus=1"]) == 2
    assert "read_csv has no option ['bogus']" in capsys.readouterr().err


# ------------------------------------------------------------- examples
def test_lumped_chain_example(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["run", str(DATA / "lumped_chain.toml"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"] == "direct"
    for method in ("lm-fbs", "jetmundsen", "determinant"):
        assert summary["max_relative_error"][method] < 1e-10, method
    direct = parquet_frf(out, "direct")
    assert {"f2", "g1"} <= set(direct.outputs)  # the bushing keeps both of its DoFs
    report = (out / "report.html").read_text()
    assert "machine: lumped module" in report and "rigid bar" in report


def test_rig_files_example_is_against_the_measured_assembly(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["run", str(DATA / "rig_files.toml"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"] == "measured"
    measured = parquet_frf(out, "measured")
    for method in ("lm-fbs", "jetmundsen"):
        assert summary["max_relative_error"][method] == pytest.approx(
            error_to(parquet_frf(out, method), measured), rel=1e-9
        )
    assert len(summary["inputs"]) == 1 + 9 + 2  # config, nine exports, B.uff, assembly.uff


def test_shipped_rig_files_are_what_synth_writes(tmp_path: Path) -> None:
    assert (
        main(
            [
                "synth",
                str(DATA / "rig_model.toml"),
                "--out",
                str(tmp_path),
                "--noise",
                "0.01",
                "--noise-model",
                "test-rig",
                "--seed",
                "7",
            ]
        )
        == 0
    )
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == sorted(p.name for p in (DATA / "rig").iterdir())
    for name in written:
        assert (tmp_path / name).read_bytes() == (DATA / "rig" / name).read_bytes(), name


def test_noise_study_of_a_structure_with_a_bushing(tmp_path: Path) -> None:
    """The exact curve is the assembly with its bushing: noise-free draws couple to it."""
    text = (DATA / "lumped_chain.toml").read_text().replace("lines = 600", "lines = 40")
    text += (
        '\n[noise]\nseed = 7\ntrials = 4\nmethods = ["lm-fbs", "primal"]\n\n'
        '[[noise.cases]]\nmodels = ["proportional"]\nlevels = [1e-9, 1e-7]\n'
    )
    result = run_study(write(tmp_path, text))
    rms = {stats.level: stats.rel_error_rms.max() for stats in result.noise.levels}
    assert rms[1e-9] < 1e-5 and rms[1e-7] == pytest.approx(100 * rms[1e-9], rel=0.5)


def test_half_car_numbers_are_the_paper_model_s(paper) -> None:
    """Coupled and reference errors of data/half_car.toml against a direct solve of the
    half-car matrices done here."""
    from pipeline.models.half_car import car

    result = run_study(DATA / "half_car.toml")
    model = car(paper)
    omega = 2 * np.pi * result.plan.frequency[:, None, None]
    truth = FRF(
        result.plan.frequency,
        np.linalg.inv(model.stiffness + 1j * omega * model.damping - omega**2 * model.mass),
        model.dofs,
        model.dofs,
    )
    for method, frf in result.methods.items():
        recorded = float(result.errors[method].max())
        assert recorded == pytest.approx(error_to(frf, truth), rel=1e-6, abs=1e-13), method
    assert float(result.errors["lm-fbs"].max()) < 1e-12
    assert result.plan.reference == "direct"


def test_the_docs_own_structure_runs(tmp_path: Path) -> None:
    page = (DATA.parent / "docs" / "user-guide" / "own-structure.md").read_text(encoding="utf-8")
    block = page.split("```toml", 1)[1].split("```", 1)[0]
    text = "\n".join(line[3:] if line.startswith("   ") else line for line in block.splitlines())
    out = tmp_path / "reports" / "my_rig"
    result = run_study(write(tmp_path, text), out)
    assert result.plan.reference == "direct"
    assert float(result.errors["lm-fbs"].max()) < 1e-12
    assert sorted(p.name for p in out.iterdir()) == ["frf.parquet", "report.html", "summary.json"]


@pytest.mark.parametrize("reference", ['model = "assembled"', None])
def test_sweep_of_a_bushing_stiffness(tmp_path: Path, reference: str | None) -> None:
    chain = random_chain(SEEDS[1])
    pair = chain.interfaces[0]
    text = (
        _head(chain)
        + "".join(lumped_entry(chain, i) for i in range(len(chain.parts)))
        + _tail(chain, reference)
        + f"\n[[coupling.compliance]]\npair = {_list(list(pair))}\n"
        'stiffness = 1e4\n\n[sweep]\nparameter = "coupling.compliance[0].stiffness"\n'
        "values = [1e3, 1e4]\n"
    )
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, text)), "--out", str(out)]) == 0
    table = pd.read_parquet(out / "sweep.parquet")
    if reference is None:
        assert table.empty
    else:
        coupled = table[table["method"].isin(["lm-fbs", "jetmundsen"])]
        assert len(coupled) == 4 and (coupled["max_relative_error"] < 1e-10).all()


def test_loss_factor_couples_exactly_and_refuses_the_modal_references(
    tmp_path: Path, capsys
) -> None:
    chain = random_chain(SEEDS[0])
    entries = "".join(lumped_entry(chain, i) for i in range(len(chain.parts)))
    entries = entries.replace(
        'name = "S0"\nmodel = "lumped"\n', 'name = "S0"\nmodel = "lumped"\nloss_factor = 0.02\n'
    )
    direct_only = _tail(chain, 'model = "assembled"\nmethods = ["direct", "determinant"]')
    result = run_study(write(tmp_path, _head(chain) + entries + direct_only))
    assert float(result.errors["lm-fbs"].max()) < 1e-10
    assert float(result.errors["determinant"].max()) < 1e-10
    defaults = run_study(write(tmp_path, _head(chain) + entries + _tail(chain)))
    assert set(defaults.references) == {"direct", "determinant"}  # the defaults that apply
    modal = _tail(chain, 'model = "assembled"\nmethods = ["direct", "modal-complex"]')
    config = write(tmp_path, _head(chain) + entries + modal)
    assert main(["run", str(config), "--out", str(tmp_path / "out")]) == 2
    assert "reference.methods: modal-complex assumes viscous damping" in capsys.readouterr().err


def test_residual_terms_have_no_assembly(tmp_path: Path, capsys) -> None:
    chain = random_chain(SEEDS[1], modal=True)
    n = len(chain.parts[0][0])
    residual = _list((1e-6 * np.eye(n)).tolist())
    entries = modal_entry(chain, 0).replace(
        'model = "modal"\n', f'model = "modal"\nresidual_flexibility = {residual}\n'
    ) + "".join(modal_entry(chain, i) for i in range(1, len(chain.parts)))
    config = write(tmp_path, _head(chain) + entries + _tail(chain))
    assert main(["run", str(config), "--out", str(tmp_path / "out")]) == 2
    assert (
        "substructures[0] have residual terms, which have no exact assembly"
        in capsys.readouterr().err
    )
    result = run_study(write(tmp_path, _head(chain) + entries + _tail(chain, None)))
    shapes = result.plan.substructures[0]
    frf = shapes.frf(chain.axis)
    plain = type(shapes)(
        shapes.name, shapes.dofs, shapes.frequencies_hz, shapes.damping_ratios, shapes.shapes
    ).frf(chain.axis)
    assert np.allclose(frf.values - plain.values, 1e-6 * np.eye(n), rtol=0, atol=1e-15)


def test_a_file_that_fails_to_read_reports_only_its_own_problem(tmp_path):
    """No knock-on 'frequency: missing' line when the only axis source failed."""
    from pipeline.config import load_config
    from pipeline.errors import ConfigError
    from pipeline.plan import prepare

    (tmp_path / "study.toml").write_text(
        '[study]\nname = "files"\n[[substructures]]\nname = "A"\nfile = "missing.uff"\n'
        '[[substructures]]\nname = "B"\nfile = "gone.uff"\n'
        '[coupling]\ninterfaces = [["1:+Z", "2:+Z"]]\n'
    )
    with pytest.raises(ConfigError) as raised:
        prepare(load_config(tmp_path / "study.toml"))
    message = str(raised.value)
    assert "substructures[0].file" in message and "substructures[1].file" in message
    assert "frequency" not in message


def test_a_measured_reference_with_more_dofs_compares_on_the_common_ones(tmp_path):
    from pipeline.config import load_config
    from pipeline.coupling import couple
    from pipeline.errors import ConfigError
    from pipeline.io import write_frf
    from pipeline.models.lumped import LumpedBuilder
    from pipeline.plan import prepare

    axis = np.linspace(1.0, 40.0, 40)
    a = (
        LumpedBuilder(["1:+Z", "2:+Z"])
        .mass("1:+Z", 1.0)
        .mass("2:+Z", 1.0)
        .spring("1:+Z", "2:+Z", 1e4)
        .spring("1:+Z", None, 2e3)
        .build()
    )
    b = LumpedBuilder(["3:+Z"]).mass("3:+Z", 0.5).spring("3:+Z", None, 5e3).build()
    exact = couple([a.frf(axis), b.frf(axis)], [("2:+Z", "3:+Z")])
    extra = exact.relabel({"1:+Z": "9:+Z"})  # a DoF the study does not have
    both = FRF(
        axis,
        np.concatenate([exact.values, extra.values[:, :1]], axis=1),
        exact.outputs + ("9:+Z",),
        exact.inputs,
    )
    write_frf(both, tmp_path / "assembly.parquet")
    text = (
        '[study]\nname = "common"\n[frequency]\nstart_hz = 1.0\nstop_hz = 40.0\n'
        'lines = 40\n[[substructures]]\nname = "A"\nmodel = "lumped"\n'
        'masses = { "1:+Z" = 1.0, "2:+Z" = 1.0 }\n'
        'springs = [["1:+Z", "2:+Z", 1e4], ["1:+Z", "ground", 2e3]]\n'
        '[[substructures]]\nname = "B"\nmodel = "lumped"\nmasses = { "3:+Z" = 0.5 }\n'
        'springs = [["3:+Z", "ground", 5e3]]\n'
        '[coupling]\ninterfaces = [["2:+Z", "3:+Z"]]\nmethods = ["lm-fbs"]\n'
        '[reference]\nfile = "assembly.parquet"\n'
    )
    (tmp_path / "study.toml").write_text(text)
    with pytest.raises(ConfigError, match=r"\['9:\+Z'\].*reference\.common_dofs = true"):
        prepare(load_config(tmp_path / "study.toml"))
    (tmp_path / "study.toml").write_text(text + "common_dofs = true\n")
    result = run_study(tmp_path / "study.toml")
    assert result.plan.measured.receptance.outputs == exact.outputs
    assert float(result.errors["lm-fbs"].max()) < 1e-10
