"""Studies over many people: ``lashgen study closed-loop`` draws people from a prior, runs each
through capture, reconstruction, the appearance fit and the model fit, and holds the prior
calibrated from the fits against the one that drew them (closed_loop.py runs the stages,
compare.py scores them, figure.py draws the profiles)."""
