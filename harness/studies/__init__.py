"""The studies of ``beadcol bench``: error against run time, stability, speed."""
