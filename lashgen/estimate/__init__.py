"""The semantic lash model from 3D strands (``fit-model``, ``calibrate``, ``stats``,
``transfer``, ``resample``): per-lash arc fits (:mod:`~lashgen.estimate.lashfit`), lid profiles
(:mod:`~lashgen.estimate.setparams`), population calibration and statistics. Plain numpy."""
