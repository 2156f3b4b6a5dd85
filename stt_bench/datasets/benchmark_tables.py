"""Facts of the public benchmarks that their folders do not carry: LaSOT's test list and
UAV123's sub-sequence frame ranges.

Both are published by the benchmarks themselves (LaSOT's ``testing_set.txt``, 70 classes x 4
videos; UAV123's ``configSeqs.m``); they are written here as tables of our own shape, checked
against got10k-toolkit's copies in the tests.
"""

from __future__ import annotations

__all__ = ["LASOT_ATTRIBUTES", "LASOT_TEST", "UAV123_ATTRIBUTES", "UAV123_SUBSEQUENCES",
           "lasot_test_names"]

#: LaSOT's 280-video test split: class -> the numbers of its 4 test videos (``<class>-<n>``).
LASOT_TEST: dict[str, tuple[int, ...]] = {
    "airplane": (1, 9, 13, 15),
    "basketball": (1, 6, 7, 11),
    "bear": (2, 4, 6, 17),
    "bicycle": (2, 7, 9, 18),
    "bird": (2, 3, 15, 17),
    "boat": (3, 4, 12, 17),
    "book": (3, 10, 11, 19),
    "bottle": (1, 12, 14, 18),
    "bus": (2, 5, 17, 19),
    "car": (2, 6, 9, 17),
    "cat": (1, 3, 18, 20),
    "cattle": (2, 7, 12, 13),
    "chameleon": (3, 6, 11, 20),
    "coin": (3, 6, 7, 18),
    "crab": (3, 6, 12, 18),
    "crocodile": (3, 4, 10, 14),
    "cup": (1, 4, 7, 17),
    "deer": (4, 8, 10, 14),
    "dog": (1, 7, 15, 19),
    "drone": (2, 7, 13, 15),
    "electricfan": (1, 10, 18, 20),
    "elephant": (1, 12, 16, 18),
    "flag": (2, 3, 5, 9),
    "fox": (2, 3, 5, 20),
    "frog": (3, 4, 9, 20),
    "gametarget": (1, 2, 7, 13),
    "gecko": (1, 5, 16, 19),
    "giraffe": (2, 10, 13, 15),
    "goldfish": (3, 7, 8, 10),
    "gorilla": (4, 6, 9, 13),
    "guitar": (3, 8, 10, 16),
    "hand": (2, 3, 9, 16),
    "hat": (1, 2, 5, 18),
    "helmet": (5, 11, 13, 19),
    "hippo": (1, 7, 9, 20),
    "horse": (1, 4, 12, 15),
    "kangaroo": (2, 5, 11, 14),
    "kite": (4, 6, 10, 15),
    "leopard": (1, 7, 16, 20),
    "licenseplate": (6, 12, 13, 15),
    "lion": (1, 5, 12, 20),
    "lizard": (1, 3, 6, 13),
    "microphone": (2, 6, 14, 16),
    "monkey": (3, 4, 9, 17),
    "motorcycle": (1, 3, 9, 18),
    "mouse": (1, 8, 9, 17),
    "person": (1, 5, 10, 12),
    "pig": (2, 10, 13, 18),
    "pool": (3, 7, 12, 15),
    "rabbit": (10, 13, 17, 19),
    "racing": (10, 15, 16, 20),
    "robot": (1, 5, 8, 19),
    "rubicCube": (1, 6, 14, 19),
    "sepia": (6, 8, 13, 16),
    "shark": (2, 3, 5, 6),
    "sheep": (3, 5, 7, 9),
    "skateboard": (3, 8, 16, 19),
    "spider": (14, 16, 18, 20),
    "squirrel": (8, 11, 13, 19),
    "surfboard": (4, 5, 8, 12),
    "swing": (10, 14, 17, 20),
    "tank": (6, 9, 14, 16),
    "tiger": (4, 6, 12, 18),
    "train": (1, 7, 11, 20),
    "truck": (3, 6, 7, 16),
    "turtle": (5, 8, 9, 16),
    "umbrella": (2, 9, 17, 19),
    "volleyball": (1, 13, 18, 19),
    "yoyo": (7, 15, 17, 19),
    "zebra": (10, 14, 16, 17),
}

#: UAV123 videos cut into sub-sequences ``<folder>_<k>``: folder -> the 1-based, inclusive
#: (first, last) frame of each part, in order. Every other video is one sequence of all its
#: annotated frames (UAV20L: every video whole).
UAV123_SUBSEQUENCES: dict[str, tuple[tuple[int, int], ...]] = {
    "bird1": ((1, 253), (775, 1477), (1573, 2437)),
    "car1": ((1, 751), (751, 1627), (1627, 2629)),
    "car16": ((1, 415), (415, 1993)),
    "car6": ((1, 487), (487, 1807), (1807, 2953), (2953, 3925), (3925, 4861)),
    "car8": ((1, 1357), (1357, 2575)),
    "group1": ((1, 1333), (1333, 2515), (2515, 3925), (3925, 4873)),
    "group2": ((1, 907), (907, 1771), (1771, 2683)),
    "group3": ((1, 1567), (1567, 2827), (2827, 4369), (4369, 5527)),
    "person12": ((1, 601), (601, 1621)),
    "person14": ((1, 847), (847, 1813), (1813, 2923)),
    "person17": ((1, 1501), (1501, 2347)),
    "person19": ((1, 1243), (1243, 2791), (2791, 4357)),
    "person2": ((1, 1189), (1189, 2623)),
    "person4": ((1, 1501), (1501, 2743)),
    "person5": ((1, 877), (877, 2101)),
    "person7": ((1, 1249), (1249, 2065)),
    "person8": ((1, 1075), (1075, 1525)),
    "truck4": ((1, 577), (577, 1261)),
    "uav1": ((1, 1555), (1555, 2377), (2473, 3469)),
}

#: The 12 UAV123 attributes in the order of the flags in its ``att/<sequence>.txt`` files.
#: LaSOT's 14 sequence attributes in the order of its toolkit's ``annos/att/<seq>.txt`` flag
#: files (one line of 14 comma-separated 0/1; ``run_tracker_performance_evaluation.m``'s
#: ``att_name`` / ``att_fig_name``; "Ration" is the toolkit's spelling, not kept here).
LASOT_ATTRIBUTES: dict[str, str] = {
    "IV": "Illumination Variation", "POC": "Partial Occlusion", "DEF": "Deformation",
    "MB": "Motion Blur", "CM": "Camera Motion", "ROT": "Rotation",
    "BC": "Background Clutter", "VC": "Viewpoint Change", "SV": "Scale Variation",
    "FOC": "Full Occlusion", "FM": "Fast Motion", "OV": "Out-of-View",
    "LR": "Low Resolution", "ARC": "Aspect Ratio Change",
}

UAV123_ATTRIBUTES: dict[str, str] = {
    "SV": "Scale Variation",
    "ARC": "Aspect Ratio Change",
    "LR": "Low Resolution",
    "FM": "Fast Motion",
    "FOC": "Full Occlusion",
    "POC": "Partial Occlusion",
    "OV": "Out-of-View",
    "BC": "Background Clutter",
    "IV": "Illumination Variation",
    "VC": "Viewpoint Change",
    "CM": "Camera Motion",
    "SOB": "Similar Object",
}


def lasot_test_names() -> list[str]:
    """The 280 test sequence names, sorted."""
    return sorted(f"{c}-{n}" for c, nums in LASOT_TEST.items() for n in nums)
