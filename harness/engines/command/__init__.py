"""A program in any language as an engine (``kind = "command"``): ``engine``.

Its input and output files are the column protocol's (``harness/engines/protocol.py``).
"""
