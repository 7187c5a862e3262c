"""numba options shared by every kernel (one place, as in stumpy's config)."""

NJIT = {"cache": True, "nogil": True, "error_model": "numpy", "boundscheck": False}
