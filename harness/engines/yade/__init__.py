"""Yade as an engine: ``engine`` (the engine, its probe and timing), ``inputs`` (the script)."""
