"""Population prior from many subjects' lash-set parameters (section 4.3, 'Eyelash Set
Parameters Calibration').

The paper limits every parameter to twice the standard deviation around the mean of all
the estimated lashes. From one parameter file per subject (each estimated by
``lashgen.estimate.setparams``) this module builds the prior in the format
``lashgen.model.prior`` reads (``Prior``, ``load_prior``), whose ``ranges`` (mean +- 2 sd)
bound the editor and truncate sampled values, and whose other fields drive
``Prior.random_person``.

Every subject counts once, whatever its number of lashes (a subject with many lashes
would otherwise define the population). Per eyelid, with S subjects, subject means m_s
(p,) and subject stds s_s (p,) of a parameter at each control point:

- ``mean``       = average of m_s: the population mean profile;
- ``subject_sd`` = sd of m_s over subjects (ddof 1): how far a person's mean profile
                   sits from the population's;
- ``spread``     = average of s_s: a typical person's within-lid std (the average
                   person's std profile, ``Prior.default_params``);
- ``spread_sd``  = sd of s_s over subjects (ddof 1): how much that fuzziness varies
                   between people;
- ``sd``         = sqrt(average of s_s^2 + variance of m_s): the sd of all lashes of all
                   subjects pooled (law of total variance), so that mean +- 2 sd is the
                   paper's range 'twice the standard deviation around the mean of all
                   the estimated eyelashes parameters'.

Density: ``mean`` = average density profile (lashes per unit u), ``subject_sd`` = its sd
over subjects. Angles are averaged as numbers (von Mises means of real lids lie well
inside (-180, 180)); their std profiles are kappa^-1/2, pooled like any other spread.
With one subject the between-subject fields are 0 and the range is mean +- 2 spread.
"""

import numpy as np

from lashgen.errors import LashgenError
from lashgen.model.params import LIDS
from lashgen.model.prior import Prior


def calibrate(params_list, *, source="lashgen calibrate"):
    """Prior from lash-set parameters, one per subject.

    Parameters
    ----------
    params_list : sequence of LashSetParams (at least one)
    source : text stored in the prior's ``source`` field

    Returns
    -------
    Prior
    """
    params_list = list(params_list)
    if not params_list:
        raise LashgenError("calibrate: no parameter sets given (need at least one subject)")
    ddof = 1 if len(params_list) > 1 else 0
    density, profiles = {}, {}
    for lid in LIDS:
        d = np.stack([p.lid(lid).density for p in params_list])  # (S, p)
        m = np.stack([p.lid(lid).mean for p in params_list])  # (S, P, p)
        s = np.stack([p.lid(lid).std for p in params_list])
        density[lid] = {"mean": d.mean(axis=0), "subject_sd": d.std(axis=0, ddof=ddof)}
        subject_sd = m.std(axis=0, ddof=ddof)
        profiles[lid] = {
            "mean": m.mean(axis=0),
            "sd": np.sqrt((s ** 2).mean(axis=0) + subject_sd ** 2),
            "spread": s.mean(axis=0),
            "subject_sd": subject_sd,
            "spread_sd": s.std(axis=0, ddof=ddof),
        }
    return Prior(density, profiles, subjects=len(params_list), source=str(source))


def summary(prior):
    """A few JSON-ready numbers about a prior: subjects, expected lashes per lid and its
    population range of the mean length at the middle of each lid."""
    from lashgen.model.params import INDEX
    from lashgen.model.profiles import integral

    out = {"subjects": prior.subjects}
    for lid in LIDS:
        lo, hi = prior.ranges(lid)
        i = INDEX["length"]
        out[lid] = {"lashes": round(float(integral(prior.density[lid]["mean"])), 1),
                    "length_range_mm_at_u_0.4": [round(float(lo[i][2]), 3), round(float(hi[i][2]), 3)]}
    return out
