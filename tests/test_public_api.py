"""The public names stay what they are, whichever submodules have been imported."""

import subprocess
import sys


def test_functions_are_not_shadowed_by_their_modules():
    # importing a submodule sets an attribute of the package of the submodule's name; a
    # module named like a public function would then replace the function (cst.sweep, ...)
    code = ("import cascade_tune as cst, importlib, pkgutil\n"
            "for m in pkgutil.iter_modules(cst.__path__):\n"
            "    importlib.import_module('cascade_tune.' + m.name)\n"
            "bad = [n for n in cst.__all__ if type(getattr(cst, n)).__name__ == 'module']\n"
            "print(bad)\n"
            "assert not bad, bad\n"
            "assert callable(cst.sweep) and callable(cst.reproduce)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
