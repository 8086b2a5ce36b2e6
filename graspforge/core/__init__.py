"""Foundations every layer uses: exit codes and errors, strict config and YAML loading, logging and
progress, rotations, deterministic Zarr writing. Imports nothing else of graspforge."""
