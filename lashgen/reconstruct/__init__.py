"""Multi-view lash reconstruction (seed paper sections 3.3-3.5): probability maps,
orientation maps, 2D growing, 3D segment matching, 3D growing, filters, and scores
against a synthetic capture's truth. Renderer-free: numpy, scipy and OpenCV only.

Imports: capture.format, camera, eye, model -> reconstruct; nothing imports reconstruct
but the CLI (``reconstruct.commands``)."""
