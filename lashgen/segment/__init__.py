"""A small lash segmenter trained on lashgen data.

``infer`` (OpenCV DNN only, no torch) runs an ONNX model tiled over large views and holds
the model shipped inside the package; ``metrics`` has the matting and mask errors;
``net``, ``augment`` and ``train`` (PyTorch, ``pip install 'lashgen[train]'``) build, train
and export it. Importing this package imports neither torch nor mitsuba.
"""
