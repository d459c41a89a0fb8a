"""The documentation: the README as the front door, the config reference and every
config example of the docs checked against the schema, the generated figures where
their generators write them, and the Sphinx site built with warnings as errors."""

from __future__ import annotations

import dataclasses
import importlib
import re
import shlex
import subprocess
import sys
import textwrap
import tomllib
from dataclasses import dataclass
from importlib.metadata import packages_distributions
from pathlib import Path

import pytest
from docutils.nodes import make_id

from benchmarks.docs_blocks import PERFORMANCE, read_block
from benchmarks.examples import pages
from pipeline.config import (
    FileSource,
    LumpedOptions,
    Substructure,
    config_from_document,
    load_config,
)
from pipeline.config_parse import documented
from pipeline.config_schema import (
    PARSED_LATER,
    section_class,
    undocumented,
    unknown_keys,
    walk,
)
from pipeline.errors import ConfigError
from pipeline.plan import prepare
from tests.conftest import ROOT

DOCS = ROOT / "docs"
README = ROOT / "README.md"


# --- the schema: every key documented -------------------------------------------------


def test_every_config_key_has_a_meaning():
    keys = list(walk())
    assert len(keys) > 200 and len({k.path for k in keys}) == len(keys)
    assert {
        "study.name",
        "substructures[].vpt.outlier_limit",
        "noise.cases[].test_rig.averages",
        "compute.scheduler",
        "tpa.assembly",
        "joints[].band_hz",
    } <= {k.path for k in keys}
    assert undocumented() == []


@dataclass(frozen=True)
class _Inner:
    documented_key: int = documented("a documented key", 0)
    bare_key: int = 0  # added without documented(...)


@dataclass(frozen=True)
class _Outer:
    inner: _Inner = documented("a table", _Inner())
    items: tuple[_Inner, ...] = documented("an array of tables", ())


def test_a_key_added_without_documentation_is_found():
    assert undocumented(_Outer) == ["inner.bare_key", "items[].bare_key"]
    assert [k.path for k in walk(_Outer)] == [
        "inner",
        "inner.documented_key",
        "inner.bare_key",
        "items[]",
        "items[].documented_key",
        "items[].bare_key",
    ]


def test_unknown_keys_follows_tables_arrays_and_the_tables_parsed_later():
    document = {
        "study": {"name": "x", "nmae": "y"},
        "substructures": [
            {"name": "a", "vpt": {"channels": "c", "chanels": "c"}},
            {"name": "b", "numerical": {"model": "lumped", "mases": {}}, "read": {"anything": 1}},
        ],
        "tpa": {"assembly": {"file": "x.uff", "flie": "y"}},
        "nosie": {},
    }
    assert unknown_keys(document) == [
        "study.nmae",
        "substructures[0].vpt.chanels",
        "substructures[1].numerical.mases",
        "tpa.assembly.flie",
        "nosie",
    ]
    assert section_class("substructures[].experimental").__name__ == "FileSource"
    with pytest.raises(KeyError, match="not a table"):
        section_class("study.name")


def _fields(cls: type) -> list[str]:
    return sorted(k.name for k in walk(cls) if "." not in k.path)


def test_the_tables_parsed_later_are_parsed_as_their_sections(tmp_path: Path):
    """PARSED_LATER says which section checks each open table; the planner must agree:
    an unknown key in each is refused with that section's allowed keys."""
    (tmp_path / "a.csv").write_text(
        "# kind: receptance\nfrequency_hz,output,input,real,imag\n"
        "1,1:+Z,1:+Z,1e-3,0\n2,1:+Z,1:+Z,1e-3,0\n"
    )
    config = tmp_path / "study.toml"
    config.write_text(
        textwrap.dedent("""\
        [study]
        name = "later"
        [frequency]
        start_hz = 1.0
        stop_hz = 2.0
        lines = 2
        [[substructures]]
        name = "a"
        model = "semm"
        numerical = { model = "lumped", masses = { "1:+Z" = 1.0 }, bogus_numerical = 1 }
        experimental = { file = "a.csv", bogus_experimental = 1 }
        [[substructures]]
        name = "b"
        model = "lumped"
        masses = { "2:+Z" = 1.0 }
        [coupling]
        interfaces = [["1:+Z", "2:+Z"]]
        [tpa]
        assembly = { file = "a.csv", bogus_tpa = 1 }
        responses = "a.csv"
        interface = ["1:+Z"]
        indicators = ["1:+Z"]
        [[joints]]
        pair = ["1:+Z", "2:+Z"]
        assembly = { file = "a.csv", bogus_joint = 1 }
        """)
    )
    with pytest.raises(ConfigError) as raised:
        prepare(load_config(config))
    message = str(raised.value)
    later = {f"{owner.__name__}.{key}": section for (owner, key), section in PARSED_LATER.items()}
    lumped = sorted(  # a lumped entry's keys: every substructure's and the lumped type's
        {f.name for f in dataclasses.fields(Substructure) if f.name != "options"}
        | {f.name for f in dataclasses.fields(LumpedOptions)}
        | {f.name for f in dataclasses.fields(FileSource)}
    )
    assert later["SemmModelOptions.numerical"] is Substructure
    expected = {
        "substructures[0].numerical.bogus_numerical": lumped,
        "substructures[0].experimental.bogus_experimental": _fields(
            later["SemmModelOptions.experimental"]
        ),
        "tpa.assembly.bogus_tpa": _fields(later["TpaSection.assembly"]),
        "joints[0].assembly.bogus_joint": _fields(later["JointSection.assembly"]),
    }
    assert len(expected) == len(PARSED_LATER)
    for path, allowed in expected.items():
        assert f"{path}: unknown key; allowed keys here: {allowed}" in message, path


# --- the docs' TOML: every key in the schema ------------------------------------------

FENCE = re.compile(r"^(?P<indent>[ ]*)```toml[ ]*\n(?P<body>.*?)^(?P=indent)```[ ]*$", re.S | re.M)
TOML_FILE = re.compile(r"<!-- toml-file: (\S+) -->\s*$")
HEADER = re.compile(r"^\[\[?[^\[\]]+\]\]?\s*(#.*)?$")


@dataclass(frozen=True)
class Block:
    """A ```toml block of a docs page."""

    page: Path
    line: int
    body: str
    file: str | None  # the shipped file it shows (<!-- toml-file: PATH --> before it)

    def __str__(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def toml_blocks() -> list[Block]:
    """Every ```toml block of the docs (indented ones in list items too) and the README."""
    found = []
    for page in [README, *pages()]:
        text = page.read_text(encoding="utf-8")
        for match in FENCE.finditer(text):
            before = text[: match.start()].rstrip("\n").rpartition("\n")[2]
            marker = TOML_FILE.search(before)
            found.append(
                Block(
                    page,
                    text.count("\n", 0, match.start()) + 1,
                    textwrap.dedent(match.group("body")),
                    marker.group(1) if marker else None,
                )
            )
    return found


BLOCKS = toml_blocks()


def commented_entries(body: str) -> list[str]:
    """Each commented-out alternative of a block (``# key = value``, ``# [table]``) as a
    small TOML document under the table header in force; comments that do not read as
    TOML are prose and left out."""
    header, commented_header, found = "", "", []
    for raw in body.splitlines():
        line = raw.strip()
        if not line.startswith("#"):
            if line:
                commented_header = ""
                if HEADER.match(line):
                    header = line
            continue
        inner = line.lstrip("#").strip()
        try:
            parsed = tomllib.loads(inner)
        except tomllib.TOMLDecodeError:
            continue
        if HEADER.match(inner):
            commented_header = inner
            found.append(inner)
        elif parsed:
            found.append(f"{commented_header or header}\n{inner}")
    return found


def test_the_docs_have_toml_examples_to_check():
    assert len(BLOCKS) >= 10
    assert (
        sum({"study", "substructures", "coupling"} <= set(tomllib.loads(b.body)) for b in BLOCKS)
        >= 2
    )
    assert sum(len(commented_entries(b.body)) for b in BLOCKS) >= 15


@pytest.mark.parametrize("block", BLOCKS, ids=str)
def test_every_toml_example_uses_keys_of_the_schema(block: Block):
    document = tomllib.loads(block.body)
    assert unknown_keys(document) == [], f"{block}: keys the config does not have"
    if {"study", "substructures", "coupling"} <= set(document):  # a whole study
        config_from_document(document, block.page)  # the project's own loader
    for entry in commented_entries(block.body):
        assert unknown_keys(tomllib.loads(entry)) == [], f"{block}: commented {entry!r}"
    if block.file is not None:
        shipped = tomllib.loads((ROOT / block.file).read_text(encoding="utf-8"))
        assert document == shipped, f"{block} is not {block.file}"


def test_the_commented_entries_are_read_under_their_table():
    body = (
        '[study]\nname = "x"\n# overrides = { m_d = 5.0 }   # note\n# prose, not TOML\n'
        '[coupling]\n# [[coupling.compliance]]\n# pair = ["a", "b"]\n'
        'methods = ["lm-fbs"]\n# nmae = 1\n'
    )
    assert commented_entries(body) == [
        "[study]\noverrides = { m_d = 5.0 }   # note",
        "[[coupling.compliance]]",
        '[[coupling.compliance]]\npair = ["a", "b"]',
        "[coupling]\nnmae = 1",
    ]
    assert unknown_keys(tomllib.loads(commented_entries(body)[-1])) == ["coupling.nmae"]


KEY_TABLE = re.compile(r"^<!-- config-keys: (?P<path>\S+) -->\n(?P<rows>(?:\|.*\n?)+)", re.M)
NAME = re.compile(r"^[A-Za-z_]\w*$")
ASSIGNED = re.compile(r"^([A-Za-z_]\w*)\s*=")


def table_keys() -> list[tuple[str, str, str]]:
    """(page, table path, key path) of every key named in a config-key table's first
    column (a table marked ``<!-- config-keys: PATH -->``)."""
    found = []
    for page in pages():
        for table in KEY_TABLE.finditer(page.read_text(encoding="utf-8")):
            for row in table.group("rows").splitlines()[2:]:
                where = table.group("path")
                for span in re.findall(r"`([^`]+)`", row.split("|")[1]):
                    span = span.strip()
                    if HEADER.match(span):
                        where = span.strip("[]")
                        found.append((page.name, "", where))
                        continue
                    try:
                        names = list(tomllib.loads(span))
                    except tomllib.TOMLDecodeError:
                        assigned = ASSIGNED.match(span)
                        names = (
                            [assigned.group(1)]
                            if assigned
                            else ([span] if NAME.match(span) else [])
                        )
                    found += [(page.name, where, name) for name in names]
    return found


def test_every_key_named_in_a_key_table_is_in_the_schema():
    keys = table_keys()
    assert len(keys) >= 30
    missing = []
    for page, where, name in keys:
        try:
            cls = section_class(where) if where else section_class(".".join(name.split(".")[:-1]))
        except KeyError as err:
            missing.append((page, where, name, str(err)))
            continue
        if unknown_keys({name.split(".")[-1]: None}, cls):
            missing.append((page, where, name, "not a key"))
    assert missing == []


# --- the README: the front door --------------------------------------------------------


def fenced_after(text: str, marker: str, language: str) -> str:
    """The body of the ```language block that follows ``marker``."""
    after = text.split(marker, 1)[1]
    return after.split(f"```{language}\n", 1)[1].split("```", 1)[0]


def test_the_readme_is_the_front_door():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 250
    for marker in ("<!-- main-command -->", "<!-- test-command -->", "<!-- docs-command -->"):
        command = fenced_after(text, marker, "sh").strip()
        assert command and "\n" not in command, marker
    docs = fenced_after(text, "<!-- docs-command -->", "sh")
    assert "python3 -m venv .venv" in docs and "pip install -e '.[docs]'" in docs
    assert "sphinx-build -W -b html docs " in docs
    links = re.findall(r"\]\((docs/[^)#]+)", text)
    assert len(links) >= 15 and [link for link in links if not (ROOT / link).is_file()] == []


def test_the_readme_example_prints_what_the_readme_says():
    text = README.read_text(encoding="utf-8")
    code = fenced_after(text, "<!-- readme-example -->", "python")
    expected = fenced_after(text, "<!-- readme-example-output -->", "text")
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == expected


def test_getting_started_shows_the_readme_s_set_up():
    page = (DOCS / "getting-started.md").read_text(encoding="utf-8")
    assert ":start-after: <!-- setup:begin -->" in page and "```{include} ../README.md" in page
    readme = README.read_text(encoding="utf-8")
    setup = readme.split("<!-- setup:begin -->", 1)[1].split("<!-- setup:end -->", 1)[0]
    assert "<!-- main-command -->" in setup and "<!-- test-command -->" in setup


# --- the docs extra ----------------------------------------------------------------------


def _requirement_names(extra: str) -> set[str]:
    table = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    requirements = table["project"]["optional-dependencies"][extra]
    return {
        re.split(r"[\[<>=!~ ;]", r, maxsplit=1)[0].lower().replace("_", "-") for r in requirements
    }


def test_the_docs_extra_has_what_the_build_loads_and_the_test_extra_has_it_too():
    docs = _requirement_names("docs")
    assert docs <= _requirement_names("test")
    conf = (DOCS / "conf.py").read_text(encoding="utf-8")
    modules = re.findall(r'^\s+"([\w.]+)",', conf.split("extensions = [", 1)[1].split("]")[0], re.M)
    theme = re.search(r'^html_theme = "(\w+)"', conf, re.M).group(1)
    local = {path.stem for path in (DOCS / "_ext").glob("*.py")}
    distributions = packages_distributions()
    needed = {
        name.lower()
        for module in [*modules, theme]
        if module not in local
        for name in distributions[module.split(".")[0]]
    }
    assert needed and needed <= docs, needed - docs


# --- generated figures: written into the performance page -------------------------------

GENERATORS = [
    "benchmarks.ingest",
    "benchmarks.fe_studies",
    "benchmarks.fe_scaling",
    "benchmarks.run",
]


def _table_header(module) -> list[str]:
    """The table header lines the generator writes (its output for no rows)."""
    name = module.__name__
    text = {
        "benchmarks.ingest": lambda: module.table([], 5),
        "benchmarks.fe_studies": lambda: module.block([], False),
        "benchmarks.fe_scaling": lambda: module.table([]),
        "benchmarks.run": lambda: module.table([], False),
    }[name]()
    return [line for line in text.splitlines() if line.startswith("|")]


@pytest.mark.parametrize("name", GENERATORS)
def test_each_benchmark_writes_its_block_into_the_performance_page(name: str, tmp_path: Path):
    module = importlib.import_module(name)
    assert module.PAGE == PERFORMANCE == DOCS / "performance.md"
    block = read_block(module.BEGIN, module.END)  # there, exactly once
    header = _table_header(module)
    assert len(header) == 2 and "\n".join(header) in block  # in the generator's format
    copy = tmp_path / "performance.md"
    original = PERFORMANCE.read_text(encoding="utf-8")
    copy.write_text(original, encoding="utf-8")
    module.write_docs("fresh figures", copy)
    start = original.index(module.BEGIN) + len(module.BEGIN) + 1
    assert copy.read_text(encoding="utf-8") == (
        original[:start] + "fresh figures\n" + original[original.index(module.END) :]
    )
    assert read_block(module.BEGIN, module.END, copy) == "fresh figures"


def test_a_missing_block_is_refused(tmp_path: Path):
    from benchmarks import ingest

    page = tmp_path / "page.md"
    page.write_text("no markers\n", encoding="utf-8")
    with pytest.raises(SystemExit, match="no <!-- ingest:begin -->"):
        ingest.write_docs("x", page)
    assert page.read_text(encoding="utf-8") == "no markers\n"


# --- the site -------------------------------------------------------------------------------


def docs_build_command(out: Path) -> list[str]:
    """The README's docs command's sphinx-build step, run with this interpreter into
    ``out``."""
    command = fenced_after(README.read_text(encoding="utf-8"), "<!-- docs-command -->", "sh")
    step = shlex.split(command.rsplit("&&", 1)[1])
    assert Path(step[0]).name == "sphinx-build" and step[-2] == "docs"
    return [sys.executable, "-m", "sphinx", *step[1:-2], "--keep-going", str(DOCS), str(out)]


def test_the_site_builds_with_warnings_as_errors(tmp_path: Path):
    out = tmp_path / "html"
    command = docs_build_command(out)
    assert "-W" in command
    done = subprocess.run(
        command, capture_output=True, text=True, cwd=ROOT, timeout=900, check=False
    )
    assert done.returncode == 0, done.stdout[-3000:] + "\n" + done.stderr[-6000:]
    reference = (out / "config-reference.html").read_text(encoding="utf-8")
    anchors = set(re.findall(r'id="(cfg-[\w-]+)"', reference))
    for key in walk():  # every key of the schema is on the page
        assert make_id("cfg-" + key.path.replace("[]", "").replace(".", "-")) in anchors, key.path
    assert "outlier_limit" in reference and "local-cluster:N" in reference
    api = (out / "api" / "pipeline.html").read_text(encoding="utf-8")
    assert 'id="pipeline.couple"' in api and 'id="pipeline.FRF"' in api
    notebook = (out / "examples" / "notebooks" / "paper_car_coupling.html").read_text(
        encoding="utf-8"
    )
    assert "lm-fbs: largest error" in notebook  # executed in the build
