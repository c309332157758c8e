"""Hardening (issue 12): every file, argument and interrupt a user can throw at the project
ends in a ``cascade_tune.errors`` exception with a message naming the file and key / line /
argument -- on the CLI ``cascade-tune: error: ...``, exit 2 (input) or 1 (run), no traceback.

One test (parametrised) per class of bad input; the property tests at the end feed random
bytes and random TOML values into the loaders.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cascade_tune as cst
from cascade_tune import load_experiment, load_machine, load_result
from cascade_tune.cli import main
from cascade_tune.errors import CascadeTuneError, InputError, OutputError, RunError
from cascade_tune.files import MARKER, OutputDir, atomic_write, read_text, resolve_input
from cascade_tune.params import machine_from_dict
from cascade_tune.process import GCodeError, ProgramError, load_process_setup, read_gcode
from cascade_tune.process.forces import load_material, material_from_dict

DATA = Path(cst.data_path("experiments")).parent
EXP_TEXT = (DATA / "experiments" / "paper_2022.toml").read_text()
NGC_TEXT = (DATA / "gcode" / "paper_2022.ngc").read_text()
MACHINE_TEXT = (DATA / "machines" / "dnm500.toml").read_text()


def _write(d: Path, name: str, text: str | bytes) -> Path:
    p = d / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


def _exp(d: Path, exp_text: str = EXP_TEXT, ngc: str | None = None) -> Path:
    """An experiment file in ``d`` (its G-code as ``g.ngc`` beside it if given)."""
    if ngc is not None:
        _write(d, "g.ngc", ngc)
        exp_text = exp_text.replace('gcode = "paper_2022"', 'gcode = "g.ngc"', 1)
    return _write(d, "e.toml", exp_text)


# =========================================================================== names vs paths


@pytest.mark.parametrize("loader, name", [(load_machine, "dnm500"),
                                          (load_experiment, "paper_2022"),
                                          (load_material, "x2crnimo17-12-2")])
def test_a_folder_in_the_working_directory_does_not_hide_a_shipped_name(tmp_path, monkeypatch,
                                                                        loader, name):
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).mkdir()           # e.g. after `cascade-tune bode dnm500 --out dnm500`
    (tmp_path / name / "x.png").write_bytes(b"")
    obj = loader(name)
    assert Path(obj.source).parent.parent == DATA


@pytest.mark.parametrize("value, kind, msg", [
    ("no/such/dir/dnm500.toml", "machines", "to use the shipped one, write the bare name"),
    ("dnm5000", "machines", "no shipped file 'dnm5000'"),
    ("./missing.toml", "machines", "file not found"),
    ("", "machines", "empty file name"),
    ("subdir", "experiments", "no shipped file"),
])
def test_names_and_paths_rule(tmp_path, monkeypatch, value, kind, msg):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "subdir").mkdir()
    with pytest.raises(InputError, match=msg):
        resolve_input(value, kind)


def test_a_directory_where_a_file_is_expected(tmp_path):
    (tmp_path / "d.toml").mkdir()
    with pytest.raises(cst.ParameterError, match="is a directory"):
        load_machine(tmp_path / "d.toml")


def test_a_path_in_an_experiment_is_relative_to_it_and_never_falls_back(tmp_path):
    # a suffix makes it a path: paper_2022.ngc beside the experiment does not exist here
    p = _write(tmp_path, "e.toml", EXP_TEXT.replace('gcode = "paper_2022"',
                                                    'gcode = "paper_2022.ngc"', 1))
    with pytest.raises(cst.ParameterError) as e:
        load_process_setup(p)
    assert e.value.key == "process.gcode" and "bare name 'paper_2022'" in str(e.value)


# =========================================================================== reading files

BAD_BYTES = {
    "binary": (b"\x00\x01\x02\xff", "binary file"),
    "utf16": ("x = 1\n".encode("utf-16"), "UTF-16"),
    "latin1": ("name = \"Drehmaschine f\xfcr\"\n".encode("latin-1"), "not UTF-8"),
}


@pytest.mark.parametrize("case", sorted(BAD_BYTES))
@pytest.mark.parametrize("loader, exc, suffix", [(load_machine, cst.ParameterError, ".toml"),
                                                 (read_gcode, GCodeError, ".ngc")])
def test_undecodable_files_are_clear_errors(tmp_path, case, loader, exc, suffix):
    data, msg = BAD_BYTES[case]
    p = _write(tmp_path, "f" + suffix, data)
    with pytest.raises(exc, match=msg) as e:
        loader(p)
    assert str(p) in str(e.value)


@pytest.mark.parametrize("what", ["toml", "gcode"])
def test_a_utf8_byte_order_mark_is_accepted(tmp_path, what):
    bom = b"\xef\xbb\xbf"
    if what == "toml":
        a = load_machine(_write(tmp_path, "m.toml", bom + MACHINE_TEXT.encode()))
        assert a.axes == load_machine("dnm500").axes
    else:
        a = read_gcode(_write(tmp_path, "g.ngc", bom + NGC_TEXT.encode()))
        assert a.segments == read_gcode(DATA / "gcode" / "paper_2022.ngc").segments


def test_an_empty_program_is_an_error(tmp_path):
    text = EXP_TEXT.split("[process.sections]")[0] + EXP_TEXT.split("C = 130")[1]
    with pytest.raises(cst.ParameterError, match="no motion") as e:
        load_process_setup(_exp(tmp_path, text, ngc="%\n(nothing)\n%\n"))
    assert e.value.key == "process.gcode"


# =========================================================================== cross-field


def _machine_variant(d: Path, old: str, new: str) -> str:
    assert old in MACHINE_TEXT
    _write(d, "m.toml", MACHINE_TEXT.replace(old, new, 1))
    return EXP_TEXT.replace('file = "dnm500"', 'file = "m.toml"', 1)


@pytest.mark.parametrize("exp_change, machine_change, key, msgs", [
    (("dt = 1e-4", "dt = 1.5e-4"), None, "process.dt",
     ["axes.x.control.T_current", "not an integer multiple", "dnm500.toml"]),
    (None, ("v_friction = 1e-4", "v_friction = 1e-9"), "process.dt",
     ["axes.x.table.v_friction", "too stiff", ">= "]),
    (("dt = 1e-4", "dt = 1e-6"), None, "process.dt", ["13.3M steps", "estimated", "GB"]),
])
def test_cross_field_checks_at_load_time(tmp_path, exp_change, machine_change, key, msgs):
    text = EXP_TEXT
    if machine_change:
        text = _machine_variant(tmp_path, *machine_change)
    if exp_change:
        assert exp_change[0] in text
        text = text.replace(*exp_change, 1)
    p = _exp(tmp_path, text)
    with pytest.raises(cst.ParameterError) as e:
        load_experiment(p)
    assert e.value.key == key and str(p) in str(e.value)
    for m in msgs:
        assert m in str(e.value)


@pytest.mark.parametrize("where, old, new, key", [
    ("machine", "k = 75000.0", "k = 1e300", "defaults.coupling.k"),
    ("machine", "mass = 480.3725398912", "mass = 4.8e-6", "axes.x.table.mass"),
    ("machine", "u_dc = 600.0", "u_dc = 6e6", "defaults.limits.u_dc"),
    ("machine", "kv = 52.96844820840719", "kv = 1e5", "defaults.gains.kv"),
    ("exp", "diameter_mm = 40.0", "diameter_mm = 4000.0", "process.cutter.diameter_mm"),
    ("exp", "a_p_mm = 2.0", "a_p_mm = 200.0", "process.workpiece.a_p_mm"),
    ("exp", "warmup = 0.3", "warmup = 1e6", "cosim.warmup"),
    ("exp", "window_margin = 50e-6", "window_margin = 5e3", "cosim.window_margin"),
])
def test_implausible_magnitudes_are_errors(tmp_path, where, old, new, key):
    if where == "machine":
        p = _write(tmp_path, "m.toml", MACHINE_TEXT.replace(old, new, 1))
        load = load_machine
    else:
        assert old in EXP_TEXT
        p = _exp(tmp_path, EXP_TEXT.replace(old, new, 1))
        load = load_experiment
    with pytest.raises(cst.ParameterError, match="not a plausible") as e:
        load(p)
    assert e.value.key == key and str(p) in str(e.value)


def test_the_plausible_table_holds_the_shipped_files_and_is_documented():
    from cascade_tune.plausible import PLAUSIBLE, table_markdown

    load_experiment("paper_2022")  # every shipped value inside its range (raises otherwise)
    doc = (Path(__file__).parents[1] / "docs" / "inputs.md").read_text()
    assert table_markdown() in doc
    assert all(lo < hi for lo, hi, _, _ in PLAUSIBLE.values())


# =========================================================================== outputs


@pytest.mark.parametrize("make, msg", [
    (lambda d: _write(d, "afile", b"x"), "exists and is not a folder"),
    (lambda d: "", "empty path"),
    (lambda d: Path("/proc/no/such"), "cannot create"),
    (lambda d: _write(d, "foreign", b"") and d, "did not write"),
])
def test_out_is_checked_before_any_work(tmp_path, make, msg):
    with pytest.raises(OutputError, match=msg):
        OutputDir(make(tmp_path))


def test_an_interrupt_keeps_the_previous_results_and_no_mixture(tmp_path):
    out = tmp_path / "run"
    with OutputDir(out) as od:
        _write(od.path, "old_only.txt", "old")
        _write(od.path, "result.txt", "old")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "old_only.txt", "result.txt"]
    with pytest.raises(KeyboardInterrupt) as e:
        with OutputDir(out) as od:
            _write(od.path, "result.txt", "new, half")
            raise KeyboardInterrupt
    assert "keeps its previous results" in e.value.__notes__[0]
    assert (out / "result.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staging folder left
    with OutputDir(out) as od:  # a completed run replaces the folder as a whole
        _write(od.path, "result.txt", "new")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "result.txt"]
    assert (out / "result.txt").read_text() == "new"


def test_atomic_write_never_truncates(tmp_path):
    p = _write(tmp_path, "r.json", "good")
    with pytest.raises(RuntimeError):
        with atomic_write(p) as fh:
            fh.write("hal")
            raise RuntimeError("crash while writing")
    assert p.read_text() == "good" and [q.name for q in tmp_path.iterdir()] == ["r.json"]


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", None])
def test_load_result_of_a_bad_file_names_it(tmp_path, content):
    p = tmp_path / "result.npz"
    if content is None:
        p.mkdir()
    else:
        p.write_bytes(content)
    with pytest.raises(InputError) as e:
        load_result(p)
    assert str(p) in str(e.value)


# =========================================================================== meaningless runs


def _short(exp):
    return exp.with_window(t_end=exp.t_start + 0.15, warmup=0.02)


def _program(old: str, new: str) -> str:
    assert old in NGC_TEXT
    return NGC_TEXT.replace(old, new)


AWAY = NGC_TEXT
for _old in ("X12.727922 Y-12.727922", "X38.678741 Y-38.678741", "X41.507168 Y-41.507168",
             "X44.335595 Y-44.335595", "X56.816030 Y-56.816030"):
    AWAY = AWAY.replace(_old, _old.replace("Y-", "Y"))


@pytest.mark.parametrize("ngc, exc, msg", [
    (_program("N110 G1 X38.678741 Y-38.678741 F398", "N110 G0 X38.678741 Y-38.678741"),
     ProgramError, r"in a rapid move \(G0\)"),
    (_program("N30 M3 S796", "N30 M5"), ProgramError, "with the spindle stopped"),
], ids=["G0 through the part", "no M3"])
def test_impossible_programs_are_errors(tmp_path, ngc, exc, msg):
    exp = load_experiment(_exp(tmp_path, ngc=ngc))
    with pytest.raises(exc, match=msg) as e:
        cst.cosimulate(_short(exp))
    assert "g.ngc:" in str(e.value) and isinstance(e.value, InputError)


def test_no_engagement_is_a_warning_and_strict_makes_it_exit_1(tmp_path, capsys):
    p = _exp(tmp_path, ngc=AWAY)
    argv = ["simulate", str(p), "--duration", "0.12", "--json"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert d["F.max"] == 0.0 and "x.peaks.top" not in d
    assert any(w.startswith("no engagement") for w in d["warnings"])
    assert "cascade-tune: warning: no engagement" in cap.err
    assert main([*argv, "--strict"]) == 1
    assert "--strict" in capsys.readouterr().err


def test_tcp_beyond_the_window_margin_is_a_warning():
    from cascade_tune.summary import result_warnings

    exp = load_experiment()
    # a stiff force-free start with a tiny margin: the TCP leaves the 1 nm window
    e = _short(exp)
    import dataclasses

    e = dataclasses.replace(e, window_margin=1e-9)
    r = cst.cosimulate(e, engine="shapely")  # the window is the shapely engine's
    assert r.meta["window_retries"] > 0 and r.meta["window_pad_max"] > 1e-9
    assert any("window_margin" in w for w in result_warnings(r))


# =========================================================================== the CLI error path

BAD_ARGV = [
    (["modes", "no/such/dir/dnm500.toml"], 2, "file not found"),
    (["modes", "dnm5000"], 2, "no shipped file"),
    (["tune", "--resonance-hz", "20"], 2, "only has an effect with --retune"),
    (["tune", "-a", "3"], 2, "only has an effect with --retune"),
    (["tune", "--retune", "-a", "0.5"], 2, "argument -a"),
    (["modes", "--axis", "q"], 2, "no such axis"),
    (["bode", "--kv-factors", "a,b"], 2, "--kv-factors"),
    (["simulate", "--section", "Q"], 2, "no section 'Q'"),
    (["simulate", "--t-start", "100"], 2, "--t-start"),
    (["simulate", "--t-end", "1e9"], 2, "not within the program"),
    (["simulate", "--kv", "1e5"], 2, "K_v must be"),
    (["simulate", "--kv", "nan"], 2, "argument --kv: must be a finite number"),
    (["simulate", "--duration", "inf"], 2, "--duration"),
    (["simulate", "--quick", "--out", ""], 2, "empty path"),
    (["sweep", "--duration", "0.1"], 2, "give the values to sweep"),
    (["sweep", "--kv", "30", "--workers", "0"], 2, "--workers"),
    (["reproduce", "--quick", "--experiment", "nosections.toml"], 2, "at least one section"),
]


@pytest.mark.parametrize("argv, code, msg", BAD_ARGV)
def test_user_errors_exit_with_a_message_and_no_traceback(tmp_path, monkeypatch, capsys, argv,
                                                          code, msg):
    monkeypatch.chdir(tmp_path)
    text = EXP_TEXT.split("[process.sections]")[0] + EXP_TEXT.split("C = 130")[1]
    _write(tmp_path, "nosections.toml", text.replace('start = "A"', "").replace(
        'end = "C"', "").replace("warmup = 0.3 ", "# "))
    assert main(argv) == code
    err = capsys.readouterr().err
    assert err.startswith("cascade-tune: error:") and msg in err, err
    assert "Traceback" not in err
    assert not list(tmp_path.glob(".*tmp*"))  # no staging folder left behind


@pytest.mark.parametrize("how", ["flag", "env"])
def test_debug_shows_the_traceback(monkeypatch, how):
    if how == "env":
        monkeypatch.setenv("CASCADE_TUNE_DEBUG", "1")
    argv = ["modes", "dnm5000"] + (["--debug"] if how == "flag" else [])
    with pytest.raises(cst.ParameterError):
        main(argv)


def test_a_broken_pipe_ends_quietly(monkeypatch, capsys):
    class Closed(io.StringIO):
        def write(self, s):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["modes", "--json"]) == 141
    assert capsys.readouterr().err == ""


def test_a_broken_pipe_of_the_console_script(tmp_path):
    # the JSON of `tune` is larger than a pipe buffer? not needed: head closes after 1 byte
    r = subprocess.run(f"{sys.executable} -m cascade_tune.cli modes --json | head -c 1",
                       shell=True, capture_output=True, text=True, timeout=120)
    assert r.stdout == "{" and "Traceback" not in r.stderr


def test_run_errors_are_exit_1():
    from cascade_tune.results import SimulationDiverged
    from cascade_tune.tuning import TuningError

    for e in (SimulationDiverged(0.1, {}, "x", None), TuningError("x")):
        assert isinstance(e, RunError) and e.exit_code == 1
    assert ProgramError("x").exit_code == 2


# =========================================================================== progress


def test_progress_covers_the_whole_run_including_the_precut():
    calls = []
    exp = _short(load_experiment())
    cst.cosimulate(exp, progress=lambda done, total: calls.append((done, total)))
    total = calls[0][1]
    assert calls[0] == (0, total) and calls[-1] == (total, total)
    assert total == pytest.approx((exp.t_end) / exp.dt, abs=2)  # from program start
    assert len(calls) > 3 and all(b[0] >= a[0] for a, b in zip(calls, calls[1:], strict=False))


# =========================================================================== property tests

_ANY = settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))


@_ANY
@given(data=st.binary(max_size=300))
def test_random_bytes_into_the_loaders(tmp_path_factory, data):
    d = tmp_path_factory.mktemp("b")
    for loader, name in ((load_machine, "m.toml"), (load_material, "x.toml"),
                         (load_process_setup, "e.toml"), (read_gcode, "g.ngc"),
                         (read_text, "t.txt"), (load_result, "r.npz")):
        p = _write(d, name, data)
        try:
            loader(p)
        except CascadeTuneError:
            pass


def _leaves(obj, path=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, (*path, k))
    else:
        yield path


def _set(obj, path, value):
    import copy

    out = copy.deepcopy(obj)
    cur = out
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = value
    return out


def _tree(none: bool):
    scalar = st.one_of(st.booleans(), st.integers(-10**20, 10**20),
                       st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
    return st.recursive(
        st.one_of(st.none(), scalar) if none else scalar,
        lambda inner: st.one_of(st.lists(inner, max_size=3),
                                st.dictionaries(st.text(max_size=5), inner, max_size=3)),
        max_leaves=5)


_values = _tree(none=True)
_MACHINE = tomllib.loads(MACHINE_TEXT)
_MATERIAL = tomllib.loads((DATA / "materials" / "x2crnimo17-12-2.toml").read_text())


@_ANY
@given(data=st.data())
def test_random_toml_values_into_the_loaders(data):
    for base, build in ((_MACHINE, machine_from_dict), (_MATERIAL, material_from_dict)):
        leaves = list(_leaves(base))
        path = data.draw(st.sampled_from(leaves))
        value = data.draw(_values)
        mutated = _set(base, path, value) if value is not None else base
        try:
            obj = build(mutated, "f.toml")
        except CascadeTuneError as e:
            assert str(e).startswith("f.toml: ")
            continue
        for v in _numbers(obj):
            assert math.isfinite(v)


def _numbers(obj):
    import dataclasses

    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            yield from _numbers(getattr(obj, f.name))
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield float(obj)


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(x)}" for k, x in v.items()) + "}"


_EXP_LINES = [ln for ln in EXP_TEXT.split('"""')[2].splitlines()
              if re.match(r"^[A-Za-z_]+ *=", ln)]


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(line=st.sampled_from(_EXP_LINES), value=_tree(none=False))
def test_random_toml_values_into_the_experiment_loader(tmp_path_factory, line, value):
    d = tmp_path_factory.mktemp("e")
    key = line.split("=")[0].strip()
    text = EXP_TEXT.replace(line, f"{key} = {_toml(value)}", 1)
    p = _exp(d, text)
    # a value the loader takes with a warning (e.g. a warm-up longer than the program before
    # the start, clipped) is a valid outcome: the warning, like an error, names the file
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always", cst.CascadeTuneWarning)
        try:
            e = load_experiment(p)
        except CascadeTuneError as err:
            assert str(p) in str(err) or "g.ngc" in str(err) or "dnm500" in str(err)
            return
    for w in seen:
        if issubclass(w.category, cst.CascadeTuneWarning):
            assert str(p) in str(w.message), w.message
    assert np.isfinite(e.setpoints.x).all()


def test_a_clipped_warm_up_loads_with_a_warning_naming_the_file(tmp_path):
    """The case the random values above found: ``warmup`` longer than the program before
    section A is clipped, with a warning (not an error) that names the file and the key."""
    line = next(ln for ln in _EXP_LINES if ln.startswith("warmup"))
    p = _exp(tmp_path, EXP_TEXT.replace(line, "warmup = 4", 1))
    with pytest.warns(cst.CascadeTuneWarning, match="cosim.warmup") as rec:
        e = load_experiment(p)
    assert str(p) in str(rec[0].message)
    assert e.warmup <= e.t_start


def test_no_unexpected_exception_type_escapes_on_a_bad_result_path():
    with pytest.raises(InputError):
        load_result(os.devnull + "/x")
