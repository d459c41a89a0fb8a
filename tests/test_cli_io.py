"""``grcfbs inspect`` and ``grcfbs convert``: exit codes, messages, nothing written on error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import EXIT_BAD_INPUT, EXIT_OK, main
from pipeline.io import read_frf
from tests.conftest import real
from tests.real_files import LOADS, REFUSED


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_every_refused_real_file_exits_2_and_writes_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    target = tmp_path / "out.parquet"
    assert main(["convert", str(real(name)), str(target)]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert f"grcfbs: error: {real(name)}" in error and REFUSED[name][0] in error
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", sorted(LOADS))
def test_every_loading_real_file_converts(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          name: str) -> None:
    target = tmp_path / "out.parquet"
    assert main(["convert", str(real(name)), str(target)]) == EXIT_OK
    outputs, inputs, kind, lines, *_, topics = LOADS[name]
    captured = capsys.readouterr()
    assert captured.out.startswith(f"{target}: {kind}, {len(outputs)} x {len(inputs)}, "
                                   f"{lines} lines")
    assert captured.err.count("grcfbs: warning: ") == len(topics)
    frf = read_frf(target)
    assert (frf.outputs, frf.inputs, frf.kind) == (outputs, inputs, kind)


def test_inspect(capsys: pytest.CaptureFixture[str]) -> None:
    good = real("ufffiles_jl/dataset58_ufb.ufb")
    assert main(["inspect", str(good)]) == EXIT_OK
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["index", "dataset", "function", "response", "reference", "kind",
                              "lines", "f_min_hz", "f_max_hz", "units", "status"]
    assert out[2].split() == ["1", "58", "FRF", "1:+Y", "22:+X", "accelerance", "801", "0",
                              "200", "NONE", "vs", "NONE", "used"]
    psd = real("pyuff/sample_dataset58_psd.uff")
    assert main(["inspect", str(good), str(psd)]) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    assert "g²/Hz vs Hz" in captured.out
    assert f"grcfbs: refused: {psd}: no FRF records" in captured.err


def test_convert_kind_precision_and_overwrite(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    source = str(real("ufffiles_jl/dataset58_ufb.ufb"))
    target = tmp_path / "r.uff"
    assert main(["convert", source, str(target), "--kind", "receptance"]) == EXIT_BAD_INPUT
    assert "at 0 Hz" in capsys.readouterr().err and not target.exists()
    assert main(["convert", source, str(target), "--kind", "receptance", "--drop-zero-hz",
                 "--precision", "single"]) == EXIT_OK
    frf = read_frf(target)
    assert frf.kind == "receptance" and frf.frequency[0] == 0.25
    assert main(["convert", source, str(target)]) == EXIT_BAD_INPUT
    assert "exists; pass overwrite=True (--overwrite)" in capsys.readouterr().err
    assert main(["convert", source, str(target), "--overwrite"]) == EXIT_OK
    np.testing.assert_allclose(read_frf(target).values, read_frf(source).values, rtol=1e-12)
    assert main(["convert", source, str(tmp_path / "r.csv"), "--precision", "single"]) == 2
    assert "--precision applies to UFF outputs only" in capsys.readouterr().err
