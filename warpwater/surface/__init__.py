"""The water surface: a displaced triangle mesh computed on the device each frame."""

from .surface import WaterSurface as WaterSurface
