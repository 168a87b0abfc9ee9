"""Loading and exporting lashgen synthetic datasets for training.

``SynthDataset`` reads a ``lashgen synth`` folder (numpy arrays, or torch tensors when
PyTorch is installed); ``export`` writes the EyelashNet matting layout and COCO instance
segmentation. Nothing here imports torch at import time.
"""

from lashgen.data.dataset import FIELDS, SynthDataset, open_dataset

__all__ = ["FIELDS", "SynthDataset", "open_dataset"]
