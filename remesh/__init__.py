"""Icosahedral remeshing of spherically parameterized meshes."""
