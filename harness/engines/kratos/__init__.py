"""KRATOS DEM as an engine.

``engine``: the engine, its probe and timing; ``inputs``: the .mdpa, materials and
parameters; ``runner``: the program KRATOS runs.
"""
