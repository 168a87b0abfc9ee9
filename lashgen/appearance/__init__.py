"""Lash thickness and colour from a capture's photos by differentiable rendering
(``lashgen fit-appearance``): :mod:`lashgen.appearance.fit` (the fit, ``AppearanceFit``),
:mod:`lashgen.appearance.render_fit` (sparse thin-lens renders and their gradients),
:mod:`lashgen.appearance.inpaint` (lashes painted out of the photos). Imports Mitsuba."""
