"""Interactive figures, apps and the 3D viewer for haptic_click.

Installed as ``haptic_click.widgets``. This package imports nothing on its own,
so ``import haptic_click.widgets`` stays cheap; import the submodule you need:

- ``haptic_click.widgets.viewer``: the viser 3D scene of the gripper turning a
  knob (``KnobViewer``, ``serve``, ``record``).
"""
