"""The numba cache is keyed by all kernel sources (kernels inline each other across files)."""

from pathlib import Path

import cascade_tune
from cascade_tune import _jit

PKG = Path(cascade_tune.__file__).resolve().parent


def test_every_kernel_module_takes_njit_from_the_keyed_cache():
    users = sorted(str(p.relative_to(PKG)) for p in PKG.rglob("*.py")
                   if "@njit" in p.read_text())
    assert users, "no kernels found"
    for rel in users:
        text = (PKG / rel).read_text()
        assert "from numba import njit" not in text, rel
        assert rel in _jit.KERNEL_SOURCES, f"{rel} has kernels but is not in KERNEL_SOURCES"


def test_cache_dir_follows_the_sources_and_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    d = _jit.cache_dir()
    assert d.parent == tmp_path / "cascade-tune" and d.name.startswith("numba-")
    assert _jit.cache_dir() == d  # deterministic
    monkeypatch.setattr(_jit, "KERNEL_SOURCES", _jit.KERNEL_SOURCES[:-1])
    assert _jit.cache_dir() != d  # another set of sources, another cache


def _subprocess(code: str, env: dict) -> str:
    import os
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, **env}, timeout=600)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_compile_parallel_compiles_the_helpers_calls_in_another_process(tmp_path):
    """compile_parallel with a fresh-interpreter helper (no fork): every second call is
    compiled there and saved to the cache, so that this process loads it (a cache hit, not
    a compile); the others in this process."""
    code = """
import numba
from cascade_tune import _jit, sweeps
from cascade_tune.disturbances import _mix, uniform
sweeps.default_start_method = lambda: "spawn"
_jit.compile_parallel([(_mix, (7,)), (uniform, (1, 2, 3))])
assert _mix.signatures and not uniform.signatures   # uniform: compiled elsewhere
sig = _jit.signature((1, 2, 3))
assert _jit.is_cached(uniform)
uniform(1, 2, 3)
print(dict(uniform.stats.cache_hits).get(sig, 0), dict(uniform.stats.cache_misses).get(sig, 0))
"""
    hits, misses = _subprocess(code, {"NUMBA_CACHE_DIR": str(tmp_path)}).split()
    assert (int(hits), int(misses)) == (1, 0)
    # the same with nothing for the helper: uniform is then compiled on its first call
    code2 = code.replace(", (uniform, (1, 2, 3))]", "]").replace(
        "assert _jit.is_cached(uniform)", "assert not _jit.is_cached(uniform)")
    hits, misses = _subprocess(code2, {"NUMBA_CACHE_DIR": str(tmp_path / "b")}).split()
    assert (int(hits), int(misses)) == (0, 1)


def test_compile_parallel_in_a_fork_compiles_every_call(tmp_path):
    """compile_parallel with a forked helper: both processes take the next call not taken
    yet (a shared index); every call is compiled, here (in this process' overloads) or in
    the helper (then this process' first call is a cache hit, not a compile)."""
    code = """
from cascade_tune import _jit
from cascade_tune.disturbances import _mix, normal, uniform
calls = [(uniform, (1, 2, 3)), (normal, (1, 2, 3)), (_mix, (7,))]
_jit.compile_parallel(calls)
here = elsewhere = 0
for d, a in calls:
    sig = _jit.signature(a)
    if sig in d.overloads:
        here += 1
        continue
    d(*a)
    assert dict(d.stats.cache_hits).get(sig, 0) == 1, d
    assert dict(d.stats.cache_misses).get(sig, 0) == 0, d
    elsewhere += 1
print(here, elsewhere)
"""
    here, elsewhere = map(int, _subprocess(code, {"NUMBA_CACHE_DIR": str(tmp_path)}).split())
    assert here + elsewhere == 3


def _loop_calltypes(args) -> set:
    """(function, argument types) of every compiled function the co-simulation loop calls,
    from numba's type inference of the loop alone (its callees load from the cache)."""
    from numba.core import compiler
    from numba.core.compiler_machinery import FunctionPass, register_pass
    from numba.core.registry import cpu_target
    from numba.core.typed_passes import NopythonTypeInference
    from numba.core.types import Dispatcher

    from cascade_tune.cosim import _cosim_loop

    @register_pass(mutates_CFG=False, analysis_only=True)
    class StopAfterTyping(FunctionPass):
        _name = "cascade_tune_stop_after_typing"

        def __init__(self):
            FunctionPass.__init__(self)

        def run_pass(self, state):
            calls = set()
            for expr, sig in state.calltypes.items():
                if getattr(expr, "op", None) != "call":
                    continue  # getitem, binop, ...
                fty = state.typemap.get(expr.func.name)
                if isinstance(fty, Dispatcher):
                    calls.add((fty.dispatcher.py_func.__name__, tuple(sig.args)))
            raise compiler._EarlyPipelineCompletion(calls)

    class TypeOnly(compiler.CompilerBase):
        def define_pipelines(self):
            pm = compiler.DefaultPassBuilder.define_nopython_pipeline(self.state)
            pm.add_pass_after(StopAfterTyping, NopythonTypeInference)
            pm.finalize()
            return [pm]

    typing, target = cpu_target.typing_context, cpu_target.target_context
    typing.refresh()
    target.refresh()
    flags = compiler.Flags()
    flags.nrt = True
    return compiler.compile_extra(typing, target, _cosim_loop.py_func, _jit.signature(args),
                                  None, flags, {}, pipeline_class=TypeOnly)


def test_the_first_compiles_calls_are_the_loops_calls(monkeypatch):
    """The calls compiled ahead of the loop on an empty cache (cosim._first_calls) have the
    argument types of the loop's own calls, so the loop links them instead of compiling its
    callees again; a call of another type (an int for a float) is not among them."""
    import cascade_tune as cst
    from cascade_tune import cosim

    seen = {}
    monkeypatch.setattr(cosim, "is_cached", lambda d: False)
    monkeypatch.setattr(cosim, "_compile_first", lambda a, s: seen.update(args=a, sweep=s))
    exp = cst.load_experiment("paper_2022").with_window(warmup=0.0)
    cst.cosimulate(exp, t_end=exp.t_start + 0.01)
    calls = cosim._first_calls(seen["args"], seen["sweep"])
    loop = _loop_calltypes(seen["args"])
    names = {n for n, _ in loop}
    ahead = {(d.py_func.__name__, _jit.signature(values)) for d, values in calls}
    for d, values in calls:
        if d is cosim.sweep_disc:  # called from Python, before the loop
            continue
        assert d.py_func.__name__ in names, d
        assert (d.py_func.__name__, _jit.signature(values)) in loop, d.py_func.__name__
    d, values = calls[0]
    wrong = (d.py_func.__name__, _jit.signature((values[0], 0, *values[2:])))  # int tx
    assert wrong not in loop
    assert loop <= ahead  # every call of the loop ahead (both drives' are one)


def test_the_compile_lock_excludes_other_processes_and_nests_in_one(tmp_path, monkeypatch):
    """compile_lock: another process cannot take it while this one holds it (and can after);
    taken again inside itself (the first compile inside compile_ahead's) it does not wait."""
    import numba

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    probe = f"""
import fcntl
fh = open({str(tmp_path / "compile.lock")!r}, "a")
try:
    fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    print("free")
except BlockingIOError:
    print("held")
"""
    with _jit.compile_lock():
        with _jit.compile_lock():  # nested: no self-deadlock
            assert _subprocess(probe, {}).strip() == "held"
        assert _subprocess(probe, {}).strip() == "held"  # still the outer one's
    assert _subprocess(probe, {}).strip() == "free"


def test_compile_ahead_does_nothing_when_compiled(monkeypatch):
    import cascade_tune as cst
    from cascade_tune import cosim

    monkeypatch.setattr(cosim, "is_cached", lambda d: True)
    assert cosim.compile_ahead(cst.load_experiment("paper_2022")) is None


def test_an_early_compile_is_taken_once_it_holds_the_lock(monkeypatch):
    """_early.start forks a child before the command's imports; take() returns it once the
    child says it holds the compile lock (one byte on a pipe), and compile_ahead then hands
    it over instead of forking another compile. A child that ends without compiling (cached
    already, an experiment that does not load) is not taken."""
    import time

    import cascade_tune as cst
    from cascade_tune import _early, cosim

    def holds_lock(experiment, w):  # the protocol only: no compile in a test
        _early._Locked(w).set()
        time.sleep(0.2)

    monkeypatch.setattr(_early, "_fork_safe", lambda: True)
    monkeypatch.setattr(_early, "_child", holds_lock)
    _early.start("paper_2022")
    assert _early._started is not None
    _early.start("paper_2022")  # a second call: the same child, none more
    child = cosim.compile_ahead(cst.load_experiment("paper_2022"))
    assert isinstance(child, _early._Child) and _early._started is None
    child.join()
    child.join()  # reaped: no error

    monkeypatch.setattr(_early, "_child", lambda experiment, w: time.sleep(1.0))
    _early.start("paper_2022")  # still on its way to the lock: taken, not forked again
    child = _early.take(timeout=0.05)
    assert isinstance(child, _early._Child)
    child.join()

    monkeypatch.setattr(_early, "_child", lambda experiment, w: None)  # ends at once
    _early.start("paper_2022")
    assert _early.take() is None and _early._started is None
    assert _early.take() is None  # nothing started


def test_an_early_compile_ends_at_once_when_compiled_or_the_input_is_bad(monkeypatch):
    """The real child: with the kernels cached it exits without taking the lock, and so it
    does on an experiment that does not load (the command reports that itself)."""
    from cascade_tune import _early

    monkeypatch.setattr(_early, "_fork_safe", lambda: True)
    for cached, spec in ((True, "paper_2022"), (False, "no_such_experiment.toml")):
        monkeypatch.setattr(_jit, "is_cached", lambda d, c=cached: c)  # seen by the fork
        _early.start(spec)
        assert _early.take(timeout=60.0) is None, spec


def test_interpreted_kernel_is_the_compiled_one_and_compiles_nothing():
    """The Jacobian's batched complex step runs the plant kernel in Python: the same values
    as the compiled kernel, and no complex signature compiled (~2.7 s of every first
    ``load_experiment``, which checks the step against the friction)."""
    import numpy as np

    import cascade_tune as cst
    from cascade_tune import plant as pl

    p = pl.axis_plant(cst.load_machine("dnm500").axes["x"])
    n = p.n_states
    before = set(pl._derivative.signatures)
    A, B = pl.linear_matrices(p, np.linspace(-1, 1, n))
    pl.output_matrices(p)
    assert not any("complex" in str(s) for s in set(pl._derivative.signatures) - before)
    rng = np.random.default_rng(0)
    f = _jit.interpreted(pl._derivative)
    assert f is _jit.interpreted(pl._derivative)  # built once
    for _ in range(20):
        x = rng.normal(size=n) * np.r_[5, 5, np.ones(p.n_mass), 50 * np.ones(p.n_mass)]
        u = rng.normal(size=3) * [100, 100, 500]
        ref, out = np.empty(n), np.empty(n)
        pl._derivative(x, u, p.pk, p.J, p.k, p.d, ref)
        f(x, u, p.pk, p.J, p.k, p.d, out)
        np.testing.assert_allclose(out, ref, rtol=1e-14, atol=1e-14 * np.max(np.abs(ref)))
