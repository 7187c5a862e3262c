"""ESyS-Particle 2.3.5 as the engine ``esys``: ``engine``, the script ``column.py``, ``guard.py``.

``column.py`` and ``guard.py`` run inside ``esysparticle`` (the system Python 3 with
``esys.lsm``: the standard library only); the engine imports ``column`` for its ``lacks``.
"""
