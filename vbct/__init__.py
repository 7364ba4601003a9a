"""vbct: a voxel-based cone tracing (VCT) global-illumination test-bed."""

__version__ = "0.1.0"
