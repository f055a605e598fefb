"""FMI 2.0 co-simulation slaves over the components (pythonfmu), and their build.

Importing :mod:`.slave` needs pythonfmu; the physics library and the components never do.
"""
