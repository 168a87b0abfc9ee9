"""Rendering with Mitsuba 3: eye-region scenes with lashes as curves, thin-lens cameras,
lighting rigs, and the labels rendered from the same scenes.

Only this package (and the fitting code that renders) imports mitsuba / drjit; call
``lashgen.render.backend.mitsuba()`` to get the module with a variant set.
"""
