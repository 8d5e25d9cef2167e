"""Dynamic wave layer (issue 17): linear water waves on a grid, exact spectral propagator."""

from .kernels import DynamicParams as DynamicParams, dynamic_sample as dynamic_sample
from .layer import DynamicWaves as DynamicWaves
