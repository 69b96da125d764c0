"""Detectors: RAM bytes or pixels in, named positions and atoms out (no planning here)."""

from sb3_prl.detectors.pixels import ColourObject, Landing, PixelDetector, PixelToRam
from sb3_prl.detectors.ram import Flag, RamDetector
from sb3_prl.detectors.regions import PlaceTracker, Region

__all__ = [
    "ColourObject",
    "Flag",
    "Landing",
    "PixelDetector",
    "PixelToRam",
    "PlaceTracker",
    "RamDetector",
    "Region",
]
