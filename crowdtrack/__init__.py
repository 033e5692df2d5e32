"""crowdtrack: tracking and counting people in drone video (Ptak & Kraft 2025, and beyond)."""

__version__ = "0.1.0"
