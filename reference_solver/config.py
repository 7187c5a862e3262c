"""numba options shared by every kernel (one place, as in stumpy's config)."""

# contract: fused multiply-adds (one rounding instead of two)
NJIT = {"cache": True, "nogil": True, "error_model": "numpy", "boundscheck": False,
        "fastmath": {"contract"}}  # fmt: skip
