"""Test stand-ins: a `Representation` whose every method says it is a stub.

`Representation` is abstract; a test model implements the methods its test
needs by subclassing `StubRepresentation`, and any other call fails loudly.
"""

from __future__ import annotations

from haptic_click.models import Representation


class StubRepresentation(Representation):
    """Every abstract method raises ``NotImplementedError`` naming itself."""

    def loss(self, batch, generator=None, options=None):
        raise NotImplementedError("stub: loss")

    def features(self, obs, actions, sample=False, generator=None):
        raise NotImplementedError("stub: features")

    def step(self, feat, action, sample=False, generator=None):
        raise NotImplementedError("stub: step")

    def predict(self, obs, actions, horizons=(1, 5, 10), generator=None):
        raise NotImplementedError("stub: predict")

    def filter(self, batch_size):
        raise NotImplementedError("stub: filter")
