"""STT layout: the surgical tool tracking data of Qiu et al. 2019, as a user holds it.

Each sequence is an OTB-layout folder (``groundtruth_rect.txt`` + ``img/NNNN.jpg``, 1920x1080
frames, 1-based OTB-format boxes). The top-level folder is the subset (the paper's
``m2cai-tool-tracking`` and ``robot-assisted-tracking``); a folder named ``train`` / ``test``
on the way gives the splits. Attributes come from each sequence's ``attrs.txt`` or from one
table for the dataset (``attributes.csv`` / ``attributes.txt`` at the root, or the file the
config names) and must be STT's 8 codes. Precision is ranked at 50 px (Qiu et al.).
"""

from __future__ import annotations

from pathlib import Path

from stt_bench.datasets.base import Dataset, DatasetError
from stt_bench.datasets.fileio import assemble, check_root, dataset_warning, find_sequence_folders
from stt_bench.datasets.otb import gt_files, load_otb_folder  # an STT sequence is an OTB folder

__all__ = ["STT_ATTRIBUTES", "STT_FRAME_SIZE", "STT_THRESHOLD", "load_stt"]

STT_ATTRIBUTES: dict[str, str] = {
    "IV": "Illumination Variation",
    "BC": "Background Clutter",
    "DEF": "Deformation",
    "OCC": "Occlusion",
    "IPR": "In-Plane Rotation",
    "SV": "Scale Variation",
    "OPR": "Out-of-Plane Rotation",
    "MB": "Motion Blur",
}
STT_FRAME_SIZE = (1920, 1080)
STT_THRESHOLD = 50.0


def load_stt(root: Path | None, *, name: str = "stt", precision_threshold: float = STT_THRESHOLD,
             attributes: Path | None = None, description: str = "") -> Dataset:
    """Every STT-layout sequence under ``root``; frames of another size are said once."""
    root = check_root(root, name)
    folders = find_sequence_folders(root, lambda p: bool(gt_files(p)))
    if not folders:
        raise DatasetError(f"{root}: no sequence found for dataset {name!r}; expected STT "
                           "layout: <subset>/<sequence>/groundtruth_rect.txt with img/0001.jpg")
    # The OTB-100 table never applies here: an STT folder named "David" is not OTB's David.
    loaded = [(f, load_otb_folder(f, use_table=False, layout="stt", vocabulary=STT_ATTRIBUTES))
              for f in folders]
    ds = assemble(root, name, loaded, precision_threshold=precision_threshold,
                  attribute_names=STT_ATTRIBUTES, attributes=attributes,
                  vocabulary=STT_ATTRIBUTES,
                  description=description or "STT layout (surgical tool tracking, 1920x1080)")
    odd = [f"{s.name} {s.image_size[0]}x{s.image_size[1]}" for s in ds
           if s.image_size is not None and tuple(s.image_size) != STT_FRAME_SIZE]
    if odd:
        dataset_warning(f"{root}: STT frames are 1920x1080 (the {precision_threshold:g} px "
                        f"threshold assumes it); {len(odd)} sequence(s) differ: "
                        f"{', '.join(odd[:4])}{' ...' if len(odd) > 4 else ''}")
    return ds
