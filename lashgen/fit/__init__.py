"""Fitting: the semantic model from 3D strands (geometry, plain numpy) and lash
thickness / colour by differentiable rendering (``lashgen.fit.appearance``, which imports
mitsuba)."""
