"""The named modes of a build. A light module, so the command line can show them without loading OpenCV."""

from __future__ import annotations

from enum import Enum


class Binarization(str, Enum):
    """How grey levels become ink or paper."""

    OTSU = "otsu"
    FIXED = "fixed"
    ADAPTIVE = "adaptive"
    EDGES = "edges"  # where the colour changes: the borders of a colour-coded plan's zones, and its lines


class WallMode(str, Enum):
    """Which wall pixels become map points."""

    FILL = "fill"  # every pixel of wall ink (the paper's method)
    OUTLINE = "outline"  # only the ink pixels that touch free space: the surfaces a LiDAR sees
    FACES = "faces"  # the outline's faces toward the building's inside, over its floor: what a robot there sees
    SURVEY = "survey"  # what a LiDAR sees: scans cast from a grid of poses in the drawing's extruded model
    AUTO = "auto"  # the survey of a building of at most 300 poses that it covers, else faces; the report says why


class PcdEncoding(str, Enum):
    """The PCD ``DATA`` line."""

    ASCII = "ascii"
    BINARY = "binary"
    BINARY_COMPRESSED = "binary_compressed"


class NeighborSearch(str, Enum):
    """Which map voxels an NDT scan point is scored against."""

    KDTREE = "kdtree"  # voxels whose centroid lies within `resolution` of the point (PCL's radius search)
    DIRECT7 = "direct7"  # the point's voxel and its 6 face neighbours (ndt_omp DIRECT7)
    DIRECT1 = "direct1"  # the point's voxel only (ndt_omp DIRECT1)


class Judge(str, Enum):
    """Whose NDT, and whose rules, decide a match."""

    PCL = "pcl"  # PCL 1.13's NormalDistributionsTransform (the paper's and Autoware.AI's)
    AUTOWARE = "autoware"  # Autoware Universe's ndt_scan_matcher: tier4 ndt_omp's multigrid NDT and its checks


class CovarianceEstimation(str, Enum):
    """How Autoware's ndt_scan_matcher estimates the covariance of a pose (``covariance_estimation_type``)."""

    FIXED = "fixed"  # output_pose_covariance as configured
    LAPLACE = "laplace"  # minus the inverse of the Hessian's x, y block
    MULTI_NDT = "multi_ndt"  # the spread of alignments started from offsets around the result
    MULTI_NDT_SCORE = "multi_ndt_score"  # the offsets weighted by a softmax of their NVTL


class UpAxis(str, Enum):
    """The axis that points up in a scan or mesh file."""

    Z = "z"
    Y = "y"  # phone and tablet apps (glTF, USDZ, most OBJ and PLY exports)


class LengthUnit(str, Enum):
    """The unit of a scan or mesh file's coordinates."""

    M = "m"
    CM = "cm"
    MM = "mm"
    FT = "ft"
    IN = "in"

    @property
    def metres(self) -> float:
        return _METRES[self.value]


_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "ft": 0.3048, "in": 0.0254}


class Verdict(str, Enum):
    """How well a scan placed in a map fits there."""

    GOOD = "good"  # registration converged with enough overlap and no rival pose
    POOR = "poor"  # too little of the scan lies on the map
    AMBIGUOUS = "ambiguous"  # starts 10 degrees apart ended at different poses that fit about as well
    GIVEN = "given"  # the pose was given and not refined (``--no-refine``): accepted as it is


class UpdateAction(str, Enum):
    """What a recorded change of a map does."""

    REMOVE = "remove"  # everything inside the region goes
    DRAWING = "drawing"  # the region is rebuilt from an updated drawing
    SCAN = "scan"  # a scan is inserted inside the region
    MERGE = "merge"  # a scan merged anywhere (a merge recorded after an update, to keep the order of edits)


class RecordingFormat(str, Enum):
    """How simulated scans are written."""

    BAG = "bag"  # a ROS 2 bag (mcap)
    PCD = "pcd"  # a folder of PCD files with stamps.txt


class InkMode(str, Enum):
    """Which ink becomes wall."""

    CLASSIFY = "classify"  # ink told apart by shape (walls, columns, doors, text, furniture...); walls kept
    ALL = "all"  # every pixel of ink is wall


class InkClass(str, Enum):
    """What a piece of a drawing's ink shows, as told by :func:`plan2pcd.drawing.classify.classify_ink`."""

    WALL = "wall"  # thick strokes, filled or hatched bands, double lines (filled between), thin lines joined to them
    COLUMN = "column"  # a solid blob of about wall thickness standing alone: a pillar
    DOOR = "door"  # a swing arc
    TEXT = "text"  # letters and numbers: rows of small shapes, and specks
    DIMENSION = "dimension"  # a straight thin line standing alone: dimension, grid and axis lines
    DASHED = "dashed"  # a row of short dashes: hidden edges, boundaries, planned areas
    FILL = "fill"  # a filled or hatched area wider than a wall: labels, zones, hatching inside rooms
    FURNITURE = "furniture"  # every other shape: furniture, machines, fittings, symbols
    # Thin lines across a gap in a solid wall, or ink of a window colour: wall below the sill and above the head.
    WINDOW = "window"
    # Only by colour (``--class NAME=#RRGGBB``), never by shape:
    MACHINE = "machine"  # a machine: up to the machine height
    ANNOTATION = "annotation"  # ink of an annotation colour: dropped

    @property
    def code(self) -> int:
        """The value of this class in a label image (0 is paper)."""
        return _INK_CODES[self.value]


_INK_CODES = {c.value: i for i, c in enumerate(InkClass, start=1)}
WALL_CLASSES = (InkClass.WALL, InkClass.COLUMN)  # the classes a build keeps unless told otherwise
COLOUR_ONLY_CLASSES = (InkClass.MACHINE, InkClass.ANNOTATION)  # never told by shape
ALWAYS_IN_MAP = (InkClass.WINDOW, InkClass.MACHINE)  # in the map at their own heights, without --keep


class MapClass(str, Enum):
    """A class of ink as chosen by colour (``--class NAME=#RRGGBB``), each with its heights in the map."""

    WALLS = "walls"  # z-min to height
    COLUMNS = "columns"  # z-min to height
    WINDOWS = "windows"  # wall below the sill and above the head
    DOORS = "doors"  # open: no points
    FURNITURE = "furniture"  # up to the furniture height
    MACHINES = "machines"  # up to the machine height
    ANNOTATION = "annotation"  # text, dimensions and the like: no points

    @property
    def ink_class(self) -> InkClass:
        """The class its ink gets in the label image."""
        return InkClass(_INK_OF_MAP[self.value])


_INK_OF_MAP = {"walls": "wall", "columns": "column", "windows": "window", "doors": "door", "furniture": "furniture",
               "machines": "machine", "annotation": "annotation"}  # fmt: skip


class GazeboGeometry(str, Enum):
    """Which shapes of a Gazebo model become the scene's triangles."""

    VISUAL = "visual"  # what a camera (and a GPU LiDAR) sees: open shelves, thin posts
    COLLISION = "collision"  # what the physics engine (and Gazebo's CPU ray sensor) uses: often boxes


class DrawingKind(str, Enum):
    """What a drawing file is, by its name: how it is read."""

    IMAGE = "image"  # PNG, JPEG, TIFF, BMP, PGM: a drawing's pixels
    OCCUPANCY = "occupancy"  # a ROS map_server YAML beside its image: occupied, free and unknown cells
    DXF = "dxf"  # CAD geometry (ezdxf)
    PDF = "pdf"  # vector paths, or a scanned page (PyMuPDF)
    IFC = "ifc"  # a building model (ifcopenshell)

    @property
    def is_geometry(self) -> bool:
        """Read as geometry in real units (no scale to give), not as pixels."""
        return self in (DrawingKind.DXF, DrawingKind.IFC)


_KIND_OF_SUFFIX = {".yaml": DrawingKind.OCCUPANCY, ".yml": DrawingKind.OCCUPANCY, ".dxf": DrawingKind.DXF,
                   ".dwg": DrawingKind.DXF, ".pdf": DrawingKind.PDF, ".ifc": DrawingKind.IFC}  # fmt: skip


def drawing_kind(path: object) -> DrawingKind:
    """The kind of a drawing file by its suffix (anything else is read as an image)."""
    suffix = str(path).rsplit(".", 1)[-1].lower() if "." in str(path) else ""
    return _KIND_OF_SUFFIX.get("." + suffix, DrawingKind.IMAGE)


class InsideClass(str, Enum):
    """The class of an occupancy map's occupied cells inside the building (``--occupied-inside``)."""

    WALLS = "walls"  # z-min to height, as the outer walls
    MACHINES = "machines"  # up to the machine height
    FURNITURE = "furniture"  # up to the furniture height

    @property
    def ink_class(self) -> InkClass:
        """The class its cells get in the label image."""
        return MapClass(self.value).ink_class
