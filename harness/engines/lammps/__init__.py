"""LAMMPS as an engine.

``engine``: the in-process engine (the Python module); ``inputs``: the data file and the
shipped scripts' variables; ``executable``: an engines file's LAMMPS command; ``timing``: a
timed run (speed study); ``collision``: one impact (collision study).
"""
