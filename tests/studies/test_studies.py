"""The studies as one protocol: every data file names engines, never Python functions, and a
bad key in a study's file is one line naming the file and the field (exit 2)."""

from __future__ import annotations

import re
import shutil

import pytest

from beadcol.harness import cli
from beadcol.harness.engines import get
from beadcol.harness.progress import ENV
from beadcol.harness.reader import InputError
from beadcol.harness.studies import STUDIES, files
from beadcol.harness.studies.study import Key, validate

# "module:function" or "package.module.function": a Python name in a string value
PYTHON_NAME = re.compile(r"""["'][A-Za-z_][\w.]*\.[A-Za-z_]\w*:[A-Za-z_]\w*["']|["']beadcol\.""")


def test_every_study_has_a_data_file_and_valid_settings():
    for name, study in STUDIES.items():
        assert (files.folder() / f"{name}.toml").is_file(), name
        assert isinstance(study.settings(), dict)
        assert callable(study.code().run), name
        assert isinstance(study.code().KEYS, tuple), name


def test_no_data_file_names_a_python_function():
    paths = sorted(files.folder().rglob("*.toml"))
    assert len(paths) > len(STUDIES)  # the stability scenes too
    for path in paths:
        values = "\n".join(line.split("#")[0] for line in path.read_text().splitlines())
        assert not PYTHON_NAME.search(values), path


def test_the_engines_have_the_capabilities_the_studies_ask_for():
    for name in STUDIES["speed"].settings()["codes"]["engines"]:
        assert callable(get(name).time_run), name
    for name in STUDIES["collisions"].settings()["engines"]:
        assert callable(get(name).impact), name
    assert get("linear").time_run is None
    assert get("linear").impact is None


@pytest.fixture
def data(tmp_path, monkeypatch):
    """A copy of the studies' data folder, read in place of the package data."""
    folder = tmp_path / "studies"
    shutil.copytree(files.folder(), folder)
    monkeypatch.setattr(files, "folder", lambda: folder)
    monkeypatch.delenv(ENV, raising=False)
    return folder


@pytest.mark.parametrize(("name", "line", "field"), [
    ("laws", 'colour = "red"', "colour"),
    ("collisions", 'impact = "beadcol.reference_solver.collision:collide"', "impact"),
    ("speed", "[timing.native]\nfunction = 'x'", "timing.native.function"),
    ("workprecision", "[twins]\nextra = 1", "twins.extra"),
    ("workprecision", "[scenes.bead]\ncolour = 1", "scenes.bead.colour"),
])  # fmt: skip
def test_an_unknown_key_is_exit_2_naming_file_and_field(data, capsys, tmp_path, name, line,
                                                        field):  # fmt: skip
    path = data / f"{name}.toml"
    text = path.read_text()
    if line.startswith("[") and line.split("\n")[0] in text:  # a key into an existing table
        head, key = line.split("\n")
        text = text.replace(head + "\n", f"{head}\n{key}\n", 1)
    else:
        text = line + "\n" + text
    path.write_text(text)
    assert cli.main(["bench", "--only", name, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"studies/{name}.toml: {field}: unknown key" in err
    assert not (tmp_path / "out" / f"{name}.csv").exists()


def test_validate_names_the_path_of_a_wrong_value():
    keys = (Key("n", "integer"), Key("t", (Key("x", check=lambda v: "" if v > 0 else "no"),),
            each="item"))  # fmt: skip
    assert validate({"n": 3, "t": [{"x": 1.0}]}, keys, "f.toml") == {"n": 3, "t": [{"x": 1.0}]}
    wrong = {"f.toml: n: missing": {"t": []}, "f.toml: n: must be an integer": {"n": 1.5},
             "f.toml: t[1].x: no": {"n": 1, "t": [{"x": -1}]},
             "f.toml: t[1].x: must be a number": {"n": 1, "t": [{"x": "a"}]}}  # fmt: skip
    for message, table in wrong.items():
        with pytest.raises(InputError, match=re.escape(message)):
            validate(table, keys, "f.toml")
