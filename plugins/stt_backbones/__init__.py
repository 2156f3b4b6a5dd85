"""Pretrained feature extractors shared by the tracker plugins (a library, not a plugin).

It registers no hook: plugins import it, so neither reaches into another's internals.
"""

from stt_backbones.mobilenetv2 import (
    INSTALL_HINT,
    BackboneError,
    FrozenMobileNetV2,
    MobileNetV2Features,
    find_imagenet_weights,
    load_imagenet_state,
)

__all__ = ["INSTALL_HINT", "BackboneError", "FrozenMobileNetV2", "MobileNetV2Features",
           "find_imagenet_weights", "load_imagenet_state"]
