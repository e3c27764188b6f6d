"""Octahedral geometry images: sampling, EXR I/O and reconstruction."""
