"""The LAMMPS input scripts of the lammps engines (package data)."""
