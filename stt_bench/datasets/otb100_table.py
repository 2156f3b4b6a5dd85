"""The OTB-100 sequence table (spec/ope.md Appendices A and B) as data, plus name lookup.

Every OTB-100 sequence has one row: the OTB (MATLAB / pysot) name, the pytracking name, the image
folder, the first and last image frame numbers, digits / extension, the ground-truth file, the
delimiter and the number of rows with a coordinate <= 0 observed in the toolkit's copy, the first
frame OPE evaluates (6 for Tiger1, whose frames 1-5 are in its initOmit list) and the attributes.
The loader uses the frame range to pair ground-truth row 1 with image ``start`` (David 300-770,
BlurCar1 247-988, ...) and to cap folders that hold more images than annotations (Diving).
"""

# ruff: noqa: E501  (the two data tables keep one sequence per line)
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["OTB100", "OTB_ATTRIBUTES", "Otb100Entry", "is_otb100_folder", "lookup", "lookup_folder"]

OTB_ATTRIBUTES: dict[str, str] = {
    "IV": "Illumination Variation",
    "SV": "Scale Variation",
    "OCC": "Occlusion",
    "DEF": "Deformation",
    "MB": "Motion Blur",
    "FM": "Fast Motion",
    "IPR": "In-Plane Rotation",
    "OPR": "Out-of-Plane Rotation",
    "OV": "Out-of-View",
    "BC": "Background Clutter",
    "LR": "Low Resolution",
}

# name  pytracking  img-dir  start  end  digits  ext  gt-file  delimiter  rows<=0  ope-start  attrs
_TABLE = """
Basketball   Basketball   Basketball/img        1  725 4 jpg groundtruth_rect.txt   comma     0   1 IV,OCC,DEF,OPR,BC
Biker        Biker        Biker/img             1  142 4 jpg groundtruth_rect.txt   comma     7   1 SV,OCC,MB,FM,OPR,OV,LR
Bird1        Bird1        Bird1/img             1  408 4 jpg groundtruth_rect.txt   comma     0   1 DEF,FM,OV
Bird2        Bird2        Bird2/img             1   99 4 jpg groundtruth_rect.txt   comma     0   1 OCC,DEF,FM,IPR,OPR
BlurBody     BlurBody     BlurBody/img          1  334 4 jpg groundtruth_rect.txt   tab       0   1 SV,DEF,MB,FM,IPR
BlurCar1     BlurCar1     BlurCar1/img        247  988 4 jpg groundtruth_rect.txt   space+tab 0 247 MB,FM
BlurCar2     BlurCar2     BlurCar2/img          1  585 4 jpg groundtruth_rect.txt   tab       0   1 SV,MB,FM
BlurCar3     BlurCar3     BlurCar3/img          3  359 4 jpg groundtruth_rect.txt   tab       0   3 MB,FM
BlurCar4     BlurCar4     BlurCar4/img         18  397 4 jpg groundtruth_rect.txt   tab       0  18 MB,FM
BlurFace     BlurFace     BlurFace/img          1  493 4 jpg groundtruth_rect.txt   tab       0   1 MB,FM,IPR
BlurOwl      BlurOwl      BlurOwl/img           1  631 4 jpg groundtruth_rect.txt   tab       0   1 SV,MB,FM,IPR
Board        Board        Board/img             1  698 5 jpg groundtruth_rect.txt   tab       1   1 SV,MB,FM,OPR,OV,BC
Bolt         Bolt         Bolt/img              1  350 4 jpg groundtruth_rect.txt   comma     0   1 OCC,DEF,IPR,OPR
Bolt2        Bolt2        Bolt2/img             1  293 4 jpg groundtruth_rect.txt   comma     0   1 DEF,BC
Box          Box          Box/img               1 1161 4 jpg groundtruth_rect.txt   tab       0   1 IV,SV,OCC,MB,IPR,OPR,OV,BC,LR
Boy          Boy          Boy/img               1  602 4 jpg groundtruth_rect.txt   comma     0   1 SV,MB,FM,IPR,OPR
Car1         Car1         Car1/img              1 1020 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,MB,FM,BC,LR
Car2         Car2         Car2/img              1  913 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,MB,FM,BC
Car24        Car24        Car24/img             1 3059 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,BC
Car4         Car4         Car4/img              1  659 4 jpg groundtruth_rect.txt   tab       0   1 IV,SV
CarDark      CarDark      CarDark/img           1  393 4 jpg groundtruth_rect.txt   comma     0   1 IV,BC
CarScale     CarScale     CarScale/img          1  252 4 jpg groundtruth_rect.txt   tab       0   1 SV,OCC,FM,IPR,OPR
ClifBar      ClifBar      ClifBar/img           1  472 4 jpg groundtruth_rect.txt   tab       0   1 SV,OCC,MB,FM,IPR,OV,BC
Coke         Coke         Coke/img              1  291 4 jpg groundtruth_rect.txt   comma     0   1 IV,OCC,FM,IPR,OPR,BC
Couple       Couple       Couple/img            1  140 4 jpg groundtruth_rect.txt   tab       0   1 SV,DEF,FM,OPR,BC
Coupon       Coupon       Coupon/img            1  327 4 jpg groundtruth_rect.txt   comma     0   1 OCC,BC
Crossing     Crossing     Crossing/img          1  120 4 jpg groundtruth_rect.txt   tab       0   1 SV,DEF,FM,OPR,BC
Crowds       Crowds       Crowds/img            1  347 4 jpg groundtruth_rect.txt   comma     1   1 IV,DEF,BC
Dancer       Dancer       Dancer/img            1  225 4 jpg groundtruth_rect.txt   comma     0   1 SV,DEF,IPR,OPR
Dancer2      Dancer2      Dancer2/img           1  150 4 jpg groundtruth_rect.txt   comma     0   1 DEF
David        David        David/img           300  770 4 jpg groundtruth_rect.txt   comma     0 300 IV,SV,OCC,DEF,MB,IPR,OPR
David2       David2       David2/img            1  537 4 jpg groundtruth_rect.txt   comma     0   1 IPR,OPR
David3       David3       David3/img            1  252 4 jpg groundtruth_rect.txt   comma     0   1 OCC,DEF,OPR,BC
Deer         Deer         Deer/img              1   71 4 jpg groundtruth_rect.txt   comma     0   1 MB,FM,IPR,BC,LR
Diving       Diving       Diving/img            1  215 4 jpg groundtruth_rect.txt   comma     0   1 SV,DEF,IPR
Dog          Dog          Dog/img               1  127 4 jpg groundtruth_rect.txt   tab       0   1 SV,DEF,OPR
Dog1         Dog1         Dog1/img              1 1350 4 jpg groundtruth_rect.txt   comma     0   1 SV,IPR,OPR
Doll         Doll         Doll/img              1 3872 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,IPR,OPR
DragonBaby   DragonBaby   DragonBaby/img        1  113 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,MB,FM,IPR,OPR,OV
Dudek        Dudek        Dudek/img             1 1145 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,DEF,FM,IPR,OPR,OV,BC
FaceOcc1     FaceOcc1     FaceOcc1/img          1  892 4 jpg groundtruth_rect.txt   tab       0   1 OCC
FaceOcc2     FaceOcc2     FaceOcc2/img          1  812 4 jpg groundtruth_rect.txt   comma     0   1 IV,OCC,IPR,OPR
Fish         Fish         Fish/img              1  476 4 jpg groundtruth_rect.txt   comma     0   1 IV
FleetFace    FleetFace    FleetFace/img         1  707 4 jpg groundtruth_rect.txt   comma     0   1 SV,DEF,MB,FM,IPR,OPR
Football     Football     Football/img          1  362 4 jpg groundtruth_rect.txt   comma     0   1 OCC,IPR,OPR,BC
Football1    Football1    Football1/img         1   74 4 jpg groundtruth_rect.txt   comma     0   1 IPR,OPR,BC
Freeman1     Freeman1     Freeman1/img          1  326 4 jpg groundtruth_rect.txt   comma     0   1 SV,IPR,OPR
Freeman3     Freeman3     Freeman3/img          1  460 4 jpg groundtruth_rect.txt   comma     0   1 SV,IPR,OPR
Freeman4     Freeman4     Freeman4/img          1  283 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,IPR,OPR
Girl         Girl         Girl/img              1  500 4 jpg groundtruth_rect.txt   tab       0   1 SV,OCC,IPR,OPR
Girl2        Girl2        Girl2/img             1 1500 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,DEF,MB,OPR
Gym          Gym          Gym/img               1  767 4 jpg groundtruth_rect.txt   comma     0   1 SV,DEF,IPR,OPR
Human2       Human2       Human2/img            1 1128 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,MB,OPR
Human3       Human3       Human3/img            1 1698 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,DEF,OPR,BC
Human4-2     Human4_2     Human4/img            1  667 4 jpg groundtruth_rect.2.txt comma     0   1 IV,SV,OCC,DEF
Human5       Human5       Human5/img            1  713 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,DEF
Human6       Human6       Human6/img            1  792 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,DEF,FM,OPR,OV
Human7       Human7       Human7/img            1  250 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,DEF,MB,FM
Human8       Human8       Human8/img            1  128 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,DEF
Human9       Human9       Human9/img            1  305 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,DEF,MB,FM
Ironman      Ironman      Ironman/img           1  166 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,MB,FM,IPR,OPR,OV,BC,LR
Jogging-1    Jogging_1    Jogging/img           1  307 4 jpg groundtruth_rect.1.txt tab       0   1 OCC,DEF,OPR
Jogging-2    Jogging_2    Jogging/img           1  307 4 jpg groundtruth_rect.2.txt comma     0   1 OCC,DEF,OPR
Jump         Jump         Jump/img              1  122 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,DEF,MB,FM,IPR,OPR
Jumping      Jumping      Jumping/img           1  313 4 jpg groundtruth_rect.txt   comma     0   1 MB,FM
KiteSurf     KiteSurf     KiteSurf/jpg          1   84 4 png groundtruth_rect.txt   comma     0   1 IV,OCC,IPR,OPR
Lemming      Lemming      Lemming/img           1 1336 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,FM,OPR,OV
Liquor       Liquor       Liquor/img            1 1741 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,MB,FM,OPR,OV,BC
Man          Man          Man/img               1  134 4 jpg groundtruth_rect.txt   comma     0   1 IV
Matrix       Matrix       Matrix/img            1  100 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,FM,IPR,OPR,BC
Mhyang       Mhyang       Mhyang/img            1 1490 4 jpg groundtruth_rect.txt   comma     0   1 IV,DEF,OPR,BC
MotorRolling MotorRolling MotorRolling/img      1  164 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,MB,FM,IPR,BC,LR
MountainBike MountainBike MountainBike/img      1  228 4 jpg groundtruth_rect.txt   comma     0   1 IPR,OPR,BC
Panda        Panda        Panda/img             1 1000 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,DEF,IPR,OPR,OV,LR
RedTeam      RedTeam      RedTeam/img           1 1918 4 jpg groundtruth_rect.txt   comma     0   1 SV,OCC,IPR,OPR,LR
Rubik        Rubik        Rubik/img             1 1997 4 jpg groundtruth_rect.txt   tab       0   1 SV,OCC,IPR,OPR
Shaking      Shaking      Shaking/img           1  365 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,IPR,OPR,BC
Singer1      Singer1      Singer1/img           1  351 4 jpg groundtruth_rect.txt   tab       0   1 IV,SV,OCC,OPR
Singer2      Singer2      Singer2/img           1  366 4 jpg groundtruth_rect.txt   comma     0   1 IV,DEF,IPR,OPR,BC
Skater       Skater       Skater/img            1  160 4 jpg groundtruth_rect.txt   comma     0   1 SV,DEF,IPR,OPR
Skater2      Skater2      Skater2/img           1  435 4 jpg groundtruth_rect.txt   comma     0   1 SV,DEF,FM,IPR,OPR
Skating1     Skating1     Skating1/img          1  400 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,DEF,OPR,BC
Skating2-1   Skating2_1   Skating2/img          1  473 4 jpg groundtruth_rect.1.txt tab       0   1 SV,OCC,DEF,FM,OPR
Skating2-2   Skating2_2   Skating2/img          1  473 4 jpg groundtruth_rect.2.txt tab       0   1 SV,OCC,DEF,FM,OPR
Skiing       Skiing       Skiing/img            1   81 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,DEF,IPR,OPR
Soccer       Soccer       Soccer/img            1  392 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,MB,FM,IPR,OPR,BC
Subway       Subway       Subway/img            1  175 4 jpg groundtruth_rect.txt   tab       0   1 OCC,DEF,BC
Surfer       Surfer       Surfer/img            1  376 4 jpg groundtruth_rect.txt   tab       0   1 SV,FM,IPR,OPR,LR
Suv          Suv          Suv/img               1  945 4 jpg groundtruth_rect.txt   comma     0   1 OCC,IPR,OV
Sylvester    Sylvester    Sylvester/img         1 1345 4 jpg groundtruth_rect.txt   tab       0   1 IV,IPR,OPR
Tiger1       Tiger1       Tiger1/img            1  354 4 jpg groundtruth_rect.txt   comma     0   6 IV,OCC,DEF,MB,FM,IPR,OPR
Tiger2       Tiger2       Tiger2/img            1  365 4 jpg groundtruth_rect.txt   comma     0   1 IV,OCC,DEF,MB,FM,IPR,OPR,OV
Toy          Toy          Toy/img               1  271 4 jpg groundtruth_rect.txt   tab       0   1 SV,FM,IPR,OPR
Trans        Trans        Trans/img             1  124 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,OCC,DEF
Trellis      Trellis      Trellis/img           1  569 4 jpg groundtruth_rect.txt   comma     0   1 IV,SV,IPR,OPR,BC
Twinnings    Twinnings    Twinnings/img         1  472 4 jpg groundtruth_rect.txt   tab       1   1 SV,OPR
Vase         Vase         Vase/img              1  271 4 jpg groundtruth_rect.txt   tab       0   1 SV,FM,IPR
Walking      Walking      Walking/img           1  412 4 jpg groundtruth_rect.txt   tab       0   1 SV,OCC,DEF
Walking2     Walking2     Walking2/img          1  500 4 jpg groundtruth_rect.txt   tab       0   1 SV,OCC,LR
Woman        Woman        Woman/img             1  597 4 jpg groundtruth_rect.txt   tab       0   1 IV,SV,OCC,DEF,MB,FM,OPR
"""

# Appendix B: 1-based absolute frame numbers never used to start a run (OTB initOmit/*.txt).
# Names as in the toolkit mirror (FaceOcc1 / RedTeam appear as Faceocc1 / Redteam there).
_INIT_OMIT = """
Basketball  8-27; 619-628; 639-659
CarScale    155-177; 202-225
Coke        7-44; 71-78; 162-167; 183-192; 197-201; 219-227; 250-275
David3      22-31; 78-91; 179-193; 236-244
Doll        2552-2573; 2632-2643; 3714-3771
Dudek       204-218; 357-372; 971-988; 1090-1116
Faceocc1    23-75; 81-148; 168-239; 272-325; 349-411; 437-593; 613-783; 814-892
Faceocc2    79-90; 128-185; 247-278; 391-520; 681-740
Football    58-65; 76-84; 279-305; 319-362
Freeman4    7-8; 16-17; 25-26; 34-38; 42-51; 61-74; 81-82; 102-103; 116-117; 126-130; 142-148; 156-168; 181-181; 184-188; 205-207; 239-256; 268-297
Girl        421-443; 451-469
Ironman     102-114; 144-145; 156-164
Jogging-1   61-83
Jogging-2   40-63
Lemming     299-379; 427-460; 552-560
Liquor      383-410; 502-510; 604-608; 723-735; 768-779; 1181-1187; 1236-1238; 1286-1289; 1318-1321; 1351-1358; 1502-1507; 1515-1521; 1606-1609
Matrix      36-40
Redteam     1521-1527
Skating1    154-189
Soccer      93-231; 350-392
Subway      37-45; 52-59; 92-101
Suv         28-58; 189-241; 506-572; 669-693; 768-792
Tiger1      1-5; 9-15; 18-29; 40-46; 56-66; 100-113; 119-128; 134-155; 167-186; 203-218; 226-241; 248-255; 288-314; 318-322; 332-354
Tiger2      72-76; 80-118; 124-153; 165-190; 196-203; 207-225; 233-276; 285-321; 325-340; 346-365
Walking     81-94
Walking2    188-233; 370-378
Woman       106-172; 189-247; 262-334; 356-413; 457-525; 544-597
"""


@dataclass(frozen=True)
class Otb100Entry:
    """One OTB-100 sequence (one target of one folder)."""

    name: str  # OTB / MATLAB / pysot spelling, e.g. "Jogging-1"
    pytracking: str  # e.g. "Jogging_1"
    folder: str  # the sequence folder, e.g. "Jogging"
    img_dir: str  # image folder inside it, e.g. "img" ("jpg" for KiteSurf)
    start: int  # image frame number of ground-truth row 1
    end: int  # image frame number of the last ground-truth row
    digits: int
    ext: str
    gt_file: str
    delimiter: str
    invalid_rows: int  # rows with a coordinate <= 0 (invalid under the OTB rule)
    ope_start: int  # first frame of the OPE segment (absolute frame number)
    attributes: tuple[str, ...]
    init_omit: tuple[tuple[int, int], ...]  # absolute, 1-based, inclusive

    @property
    def n_rows(self) -> int:
        return self.end - self.start + 1

    @property
    def target(self) -> int | None:
        """The target number of a multi-target folder (Jogging-1 -> 1), else None."""
        if "-" in self.name:
            return int(self.name.rsplit("-", 1)[1])
        return None

    @property
    def aliases(self) -> tuple[str, ...]:
        """Other toolkits' spellings: pytracking (Jogging_1), got10k (Jogging.1; Human4 for
        Human4-2, the folder's only non-empty target there), vot-toolkit (Jogging1), and the
        lower-case form of the pristine toolkit's file names (jogging-1)."""
        out: list[str] = [self.pytracking]
        if self.target is not None:
            base = self.folder
            out += [base] if self.name == "Human4-2" else [f"{base}.{self.target}"]
            out.append(f"{base}{self.target}")
        out.append(self.name.lower())
        seen: list[str] = []
        for a in out:
            if a != self.name and a not in seen:
                seen.append(a)
        return tuple(seen)


def _parse_omit(text: str) -> dict[str, tuple[tuple[int, int], ...]]:
    out: dict[str, tuple[tuple[int, int], ...]] = {}
    for line in text.strip().splitlines():
        name, _, spans = line.partition(" ")
        pairs = []
        for span in spans.split(";"):
            a, b = span.strip().split("-")
            pairs.append((int(a), int(b)))
        out[name.lower()] = tuple(pairs)
    return out


def _parse_table() -> dict[str, Otb100Entry]:
    omit = _parse_omit(_INIT_OMIT)
    entries: dict[str, Otb100Entry] = {}
    for line in _TABLE.strip().splitlines():
        name, pyt, img, start, end, nz, ext, gt, delim, bad, ope, attrs = line.split()
        folder, img_dir = img.split("/")
        entries[name] = Otb100Entry(
            name=name, pytracking=pyt, folder=folder, img_dir=img_dir, start=int(start),
            end=int(end), digits=int(nz), ext=ext, gt_file=gt, delimiter=delim,
            invalid_rows=int(bad), ope_start=int(ope), attributes=tuple(attrs.split(",")),
            init_omit=omit.get(name.lower(), ()),
        )
    return entries


OTB100: dict[str, Otb100Entry] = _parse_table()

# Every spelling (case-insensitive) -> entry, and (folder, gt file) -> entry.
_BY_NAME: dict[str, Otb100Entry] = {}
for _e in OTB100.values():
    for _n in (_e.name, *_e.aliases):
        _BY_NAME.setdefault(_n.lower(), _e)
_BY_FOLDER: dict[tuple[str, str], Otb100Entry] = {
    (_e.folder.lower(), _e.gt_file.lower()): _e for _e in OTB100.values()
}
_FOLDERS: frozenset[str] = frozenset(e.folder.lower() for e in OTB100.values())


def lookup(name: str) -> Otb100Entry | None:
    """The entry for any spelling of an OTB-100 name (case-insensitive), else None."""
    return _BY_NAME.get(name.lower())


def lookup_folder(folder: str, gt_file: str) -> Otb100Entry | None:
    """The entry for ground-truth file ``gt_file`` in an OTB-100 folder, else None."""
    return _BY_FOLDER.get((folder.lower(), gt_file.lower()))


def is_otb100_folder(folder: str) -> bool:
    """Whether ``folder`` is the name of an OTB-100 sequence folder (case-insensitive)."""
    return folder.lower() in _FOLDERS
