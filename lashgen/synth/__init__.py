"""The labelled synthetic dataset generator (``lashgen synth``): per-sample work units
drawn from (seed, index), isolated worker processes, a crash-safe manifest."""
