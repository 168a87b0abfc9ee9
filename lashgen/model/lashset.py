"""A sampled set of lashes: one row per lash, all parameters as arrays."""

from dataclasses import dataclass, fields

import numpy as np

from lashgen.model.lash import along_lash, lash_curves
from lashgen.model.params import LIDS

LID_CODE = {lid: i for i, lid in enumerate(LIDS)}


@dataclass
class LashSet:
    """Lashes with their model parameters (units as in ``lashgen.model.params.UNITS``).

    eyelid (n,) int8: 0 upper, 1 lower; u, v, length, curvature, yaw, pitch, roll (n,);
    (u, v) are the lash's parameters; its root is that point clamped onto the eye's
    implantation area (they differ only where v exceeds a narrow lid corner);
    thickness (n, p) radii along the lash; albedo (n, p, 3); melanin (n, p, 2)
    (eumelanin, pheomelanin); roots (n, 3) mm and frames (n, 3, 3) on the eye.
    """

    eyelid: np.ndarray
    u: np.ndarray
    v: np.ndarray
    length: np.ndarray
    curvature: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    thickness: np.ndarray
    albedo: np.ndarray
    melanin: np.ndarray
    roots: np.ndarray
    frames: np.ndarray

    def __len__(self):
        return len(self.u)

    @property
    def count(self):
        return len(self.u)

    def lid_mask(self, lid):
        return self.eyelid == LID_CODE[lid]

    def subset(self, mask):
        return LashSet(**{f.name: getattr(self, f.name)[mask] for f in fields(self)})

    @staticmethod
    def concatenate(sets):
        return LashSet(**{f.name: np.concatenate([getattr(s, f.name) for s in sets]) for f in fields(LashSet)})

    def curves(self, samples=16):
        """Centre lines: points (n, samples, 3) mm and unit tangents (n, samples, 3)."""
        return lash_curves(self.roots, self.frames, self.length, self.curvature, self.yaw, self.pitch,
                           self.roll, samples=samples)

    def radii(self, samples=16):
        """(n, samples) radius along each lash, mm."""
        return along_lash(self.thickness, samples)

    def albedos(self, samples=16):
        """(n, samples, 3) linear RGB albedo along each lash."""
        return along_lash(self.albedo, samples)

    def melanins(self, samples=16):
        """(n, samples, 2) eumelanin and pheomelanin along each lash."""
        return along_lash(self.melanin, samples)

    def params_of(self, i):
        """Model parameters of lash i as a JSON-ready dict (the strands file's 'params')."""
        return {
            "u": float(self.u[i]), "v": float(self.v[i]), "length": float(self.length[i]),
            "curvature": float(self.curvature[i]), "yaw": float(self.yaw[i]), "pitch": float(self.pitch[i]),
            "roll": float(self.roll[i]), "thickness": [float(x) for x in self.thickness[i]],
            "albedo": [[float(c) for c in a] for a in self.albedo[i]],
            "eumelanin": [float(x) for x in self.melanin[i, :, 0]],
            "pheomelanin": [float(x) for x in self.melanin[i, :, 1]],
        }
