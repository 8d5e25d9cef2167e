"""Foam and spray (issue 21): a persistent foam density field advected with the water, and
ballistic spray particles with air drag; docs/foam.md.

Data flow: after ``waves``, ``surface``, ``bodies`` and ``flow`` (it samples wave models and
queries the water height), before ``io``.
"""

from .field import FoamField, FoamSettings
from .spray import SprayParticles, SpraySettings

__all__ = ["FoamField", "FoamSettings", "SprayParticles", "SpraySettings"]
