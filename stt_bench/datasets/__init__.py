"""Datasets: the sequence model and the layout loaders (OTB, STT, VOT, video); the synthetic
surgical generator is a plugin (``plugins/stt_synth``)."""

from stt_bench.datasets.base import Dataset, DatasetError, DatasetSpec, Sequence
from stt_bench.media.images import read_rgb

__all__ = ["Dataset", "DatasetError", "DatasetSpec", "Sequence", "read_rgb"]
