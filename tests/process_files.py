"""A minimal process experiment for the tests that read TOML files (with the ``exp_dir``
fixture of conftest.py, which writes its one-line G-code ``g.ngc``)."""

MINIMAL_PROCESS = """
name = "t"
[process]
gcode = "g.ngc"
material = "x2crnimo17-12-2"
[process.workpiece]
shape = "rectangle"
width_mm = 10.0
height_mm = 20.0
center_mm = [0.0, 0.0]
a_p_mm = 1.0
[process.cutter]
diameter_mm = 10.0
teeth = 2
"""
