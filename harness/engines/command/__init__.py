"""A program in any language as an engine (``kind = "command"``): ``engine``, ``inputs``."""
