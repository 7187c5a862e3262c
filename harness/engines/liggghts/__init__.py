"""LIGGGHTS-PUBLIC as an engine.

``engine``: the engine, its probe and timing; ``inputs``: the deck from ``templates/column.lig``.
"""
