"""The build recipe: every parameter of a map, validated, saved beside the map and loadable to rebuild it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.io.yamlfile import read_yaml
from plan2pcd.modes import (
    ALWAYS_IN_MAP,
    COLOUR_ONLY_CLASSES,
    WALL_CLASSES,
    Binarization,
    DrawingKind,
    InkClass,
    InkMode,
    InsideClass,
    LengthUnit,
    MapClass,
    PcdEncoding,
    UpAxis,
    UpdateAction,
    WallMode,
    drawing_kind,
)
from plan2pcd.validation import parse_colour, revised, validated

RECIPE_VERSION = 1
INVALID = "invalid recipe: "
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Point = tuple[float, float]
Rect = tuple[int, int, int, int]


class _Section(BaseModel):
    # Every number of a recipe is finite: an infinite height or a NaN gap is refused here, before any work.
    model_config = ConfigDict(extra="forbid", frozen=True, use_enum_values=False, allow_inf_nan=False)


class ScalePair(_Section):
    """Two pixel positions (x, y) on the drawing and their true distance in metres."""

    p1_px: Point
    p2_px: Point
    length_m: PositiveFloat


class ScaleArea(_Section):
    """A room as drawn (its corners in pixels, in order around it) and its true area in square metres."""

    polygon_px: Annotated[list[Point], Field(min_length=3, max_length=1000)]
    area_m2: PositiveFloat


def _colour(v: Any) -> Any:
    return parse_colour(v) if isinstance(v, str) else v


class Preprocess(_Section):
    """How the drawing's wall ink is found."""

    binarization: Binarization = Binarization.OTSU
    threshold: Annotated[int, Field(ge=0, le=255)] | None = None
    block_size_px: Annotated[int, Field(ge=3)] = 51
    adaptive_offset: float = 10.0
    edge_step: Annotated[int, Field(ge=1, le=255)] = 16  # edges: a colour step (any channel, 0-255) that is ink
    invert: bool = False
    wall_color: tuple[int, int, int] | None = None
    color_tolerance: Annotated[float, Field(ge=0)] = 60.0
    min_area_px: Annotated[int, Field(ge=0)] = 0
    min_thickness_px: Annotated[int, Field(ge=0)] = 0
    ignore: list[Rect] = []
    crop: Rect | None = None
    ink: InkMode = InkMode.ALL  # classify: only the ink told apart as walls (and columns) is wall
    max_wall_thickness_m: Annotated[float, Field(gt=0, le=100.0)] = 0.6  # ... double lines up to this apart
    keep: list[InkClass] = []  # ... classes kept as wall besides walls and columns (furniture: at its height)
    classes: dict[MapClass, tuple[int, int, int]] = {}  # ink of this RGB colour (within the tolerance) is this class
    scanned: bool = False  # a scanned sheet: paper light evened out; skew, frame and title block reported
    # An occupancy map's occupied cells inside the building, away from its outer walls (racks, machines, stacks):
    # this class, at its height. Outer walls: the cells within envelope_m of the outside.
    occupied_inside: InsideClass = InsideClass.WALLS
    envelope_m: Annotated[float, Field(gt=0, le=100.0)] = 0.2

    @property
    def reads_colour(self) -> bool:
        """Whether the drawing is read in colour (a wall colour, class colours or edges), else in grey."""
        return self.wall_color is not None or bool(self.classes) or self.binarization is Binarization.EDGES

    @field_validator("wall_color", mode="before")
    @classmethod
    def _colour_text(cls, v: Any) -> Any:
        """A colour may come as "#RRGGBB" or "R,G,B" text, as on the command line."""
        return _colour(v)

    @field_validator("classes", mode="before")
    @classmethod
    def _class_colours_text(cls, v: Any) -> Any:
        return {k: _colour(c) for k, c in v.items()} if isinstance(v, dict) else v

    @model_validator(mode="after")
    def _check(self) -> Preprocess:
        if self.keep and self.ink is not InkMode.CLASSIFY:
            raise ValueError(f"keep ({', '.join(c.value for c in self.keep)}) goes with ink: classify, not ink: "
                             f"{self.ink.value}")  # fmt: skip
        if any(c in WALL_CLASSES for c in self.keep):
            raise ValueError(f"walls and columns are always kept; keep takes the other classes, got "
                             f"{', '.join(c.value for c in self.keep)}")  # fmt: skip
        if own := [c.value for c in self.keep if c in COLOUR_ONLY_CLASSES or c in ALWAYS_IN_MAP]:
            raise ValueError(f"keep takes classes told by shape that the map leaves out; {', '.join(own)}: windows "
                             "and machines are always in the map, and machine and annotation come(s) by colour only "
                             "(--class NAME=#RRGGBB)")  # fmt: skip
        self._check_classes()
        if self.binarization is Binarization.FIXED and self.threshold is None:
            raise ValueError("fixed binarization needs a threshold (0-255)")
        if self.threshold is not None and self.binarization is Binarization.OTSU:
            raise ValueError("a threshold goes with fixed binarization; Otsu picks its own")
        if self.binarization is Binarization.EDGES:
            given = [name for name, on in [("a threshold", self.threshold is not None), ("--invert", self.invert),
                                            ("a wall colour", self.wall_color is not None),
                                            ("--scanned", self.scanned)] if on]  # fmt: skip
            if given:
                raise ValueError(f"edge binarization takes the borders where the colour changes (--edge-step), "
                                 f"not {' and '.join(given)}: expected those with otsu, fixed or adaptive "
                                 "binarization")  # fmt: skip
        if self.block_size_px % 2 == 0:
            raise ValueError(f"block_size_px must be odd, got {self.block_size_px}")
        if self.wall_color is not None and not all(0 <= c <= 255 for c in self.wall_color):
            raise ValueError(f"wall_color components must be 0-255, got {self.wall_color}")
        for name, rect in [("ignore", r) for r in self.ignore] + [("crop", self.crop)]:
            if rect is not None and not (rect[2] > rect[0] and rect[3] > rect[1]):
                raise ValueError(f"{name} region {rect} must be X0,Y0,X1,Y1 with X1 > X0 and Y1 > Y0")
        return self

    def _check_classes(self) -> None:
        if not self.classes:
            return
        if self.wall_color is not None:
            raise ValueError("wall_color and classes do not go together: give the wall colour as a class "
                             "(--class walls=#RRGGBB)")  # fmt: skip
        for name, rgb in self.classes.items():
            if not all(0 <= c <= 255 for c in rgb):
                raise ValueError(f"the colour of class {name.value} must have components 0-255, got {list(rgb)}")
        items = list(self.classes.items())
        for i, (a, rgb_a) in enumerate(items):
            for b, rgb_b in items[i + 1 :]:
                dist = sum((x - y) ** 2 for x, y in zip(rgb_a, rgb_b, strict=True)) ** 0.5
                if dist <= self.color_tolerance:
                    raise ValueError(
                        f"classes {a.value} ({hex_colour(rgb_a)}) and {b.value} ({hex_colour(rgb_b)}) have colours "
                        f"{dist:.0f} apart, within the colour tolerance {self.color_tolerance:g}: expected a "
                        "colour of its own for each class (or a lower --color-tolerance)"
                    )


def hex_colour(rgb: tuple[int, int, int]) -> str:
    """(R, G, B) as ``#rrggbb``."""
    return "#" + "".join(f"{c:02x}" for c in rgb)


class Scale(_Section):
    """Metres per pixel, given one of three ways, and the pixel that becomes the map origin."""

    # A pixel of a drawing spans at least a micrometre and at most 10 m; scans run from 1 to 100,000 dpi.
    metres_per_pixel: Annotated[float, Field(ge=1e-6, le=10.0)] | None = None
    dpi: Annotated[float, Field(ge=1.0, le=1e5)] | None = None
    drawing_scale: Annotated[float, Field(gt=0, le=1e6)] | None = None
    pairs: list[ScalePair] = []
    area: ScaleArea | None = None  # a room's known area
    # With several pairs, one whose residual is above this share of its length stops the build ...
    max_pair_residual: Annotated[float, Field(ge=0, le=1)] = 0.02
    accept_residuals: bool = False  # ... unless accepted
    origin_px: Point | None = None
    rotate_deg: float = 0.0

    @model_validator(mode="after")
    def _one_source(self) -> Scale:
        if sum(self._sources()) > 1:
            raise ValueError("give the scale one way only: metres per pixel, dpi with drawing scale, pairs, or an "
                             "area")  # fmt: skip
        return self

    def _sources(self) -> list[bool]:
        return [self.metres_per_pixel is not None, self.dpi is not None or self.drawing_scale is not None,
                bool(self.pairs), self.area is not None]  # fmt: skip

    @property
    def given(self) -> bool:
        """Whether a scale (or an origin or rotation) is given at all."""
        return any(self._sources()) or self.origin_px is not None or bool(self.rotate_deg)

    def check_for(self, kind: DrawingKind) -> None:
        """Refuse a scale that the kind of drawing does not take, or the lack of one it needs."""
        if kind.is_geometry or kind is DrawingKind.OCCUPANCY:
            if self.given:
                what = "the map YAML's resolution and origin set" if kind is DrawingKind.OCCUPANCY else \
                    "the file's own units set"  # fmt: skip
                fix = "" if kind is DrawingKind.OCCUPANCY else " (give --units to override them, --origin X,Y " \
                    "in drawing units to move the origin)"  # fmt: skip
                raise ValueError(f"a {kind.value.upper() if kind.is_geometry else 'map YAML'} drawing takes no "
                                 f"scale, origin pixel or rotation: {what} its frame{fix}")  # fmt: skip
            return
        if not any(self._sources()):
            raise ValueError(NO_SCALE_PDF if kind is DrawingKind.PDF else NO_SCALE)
        if self.dpi is not None and self.drawing_scale is None:
            raise ValueError("--dpi and --drawing-scale go together (a 1:N drawing scanned at D dpi)")
        if kind is DrawingKind.IMAGE and self.drawing_scale is not None and self.dpi is None:
            raise ValueError("--dpi and --drawing-scale go together (a 1:N drawing scanned at D dpi)")


NO_SCALE = (
    'no scale given: use --metres-per-pixel S, or --dpi D with --drawing-scale N, or --pair "X1,Y1 X2,Y2 LENGTH", '
    'or --area "X1,Y1 X2,Y2 X3,Y3 ... AREA"'
)
NO_SCALE_PDF = (
    'no scale given: use --drawing-scale N (a 1:N plot; PDF units are 1/72 inch), or --pair "X1,Y1 X2,Y2 LENGTH" '
    "or --area in page points"
)


class Source(_Section):
    """How drawings that are not images are read: CAD files, PDF pages and building models."""

    units: LengthUnit | None = None  # DXF: the drawing unit [default: $INSUNITS]
    origin: Point | None = None  # DXF: drawing units; PDF: page points; IFC: metres; becomes the map origin
    layers: dict[MapClass, list[str]] = {}  # DXF, PDF layers: name patterns (globs) of a class, before the defaults
    paper_space: bool = False  # DXF: read the paper space layouts too
    page: Annotated[int, Field(ge=1)] = 1  # PDF: the page (from 1)
    storey: str | None = None  # IFC: the storey by name [default: the only one, else the lowest with walls]

    @model_validator(mode="after")
    def _check(self) -> Source:
        for name, patterns in self.layers.items():
            if not patterns or any(not p.strip() for p in patterns):
                raise ValueError(f"layer patterns of class {name.value} must be non-empty, got {patterns}")
        return self


class Sampling(_Section):
    """How wall pixels become evenly spaced points."""

    walls: WallMode = WallMode.AUTO  # chosen by the localization figures of docs/drawings.md
    gap_m: Annotated[float, Field(ge=0.001, le=100.0)] = 0.2  # a millimetre to 100 m
    spacing_tolerance: Annotated[float, Field(ge=0, le=0.5)] = 0.05
    jitter_m: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    seed: Annotated[int, Field(ge=0)] = 0
    survey_spacing_m: Annotated[float, Field(gt=0, le=1000.0)] = 2.0  # --walls survey: grid of LiDAR poses
    survey_height_m: Annotated[float, Field(gt=0, le=1000.0)] = 1.0  # ... at this height
    survey_clearance_m: Annotated[float, Field(ge=0, le=100.0)] = 0.5  # ... at least this far from walls
    survey_close_m: Annotated[float, Field(ge=0, le=100.0)] = 6.0  # openings up to this wide close the building
    survey_seeds_m: list[tuple[float, float]] = []  # map points in the free space to survey (else: all inside)
    survey_lidar: str = "vlp16"  # ... with this LiDAR model (vlp16 or a YAML file)
    survey_min_coverage: Annotated[float, Field(ge=0, le=1)] = 0.9  # share of the walls the survey must see
    survey_accept_partial: bool = False  # ... or build the partial map all the same (said in the report)


class Extrusion(_Section):
    """Heights of the wall points, and optional floor points."""

    z_min_m: Annotated[float, Field(ge=-1000.0, le=1000.0)] = 0.0
    height_m: Annotated[float, Field(gt=0, le=1000.0)] = 3.0
    z_gap_m: Annotated[float, Field(ge=0.001, le=1000.0)] | None = None
    floor: bool = False
    floor_close_m: Annotated[float, Field(ge=0, le=100.0)] = 6.0  # a factory's gates (4 m on the sample) close
    ceiling_m: Annotated[float, Field(gt=0, le=1000.0)] | None = None  # --walls survey: a ceiling at this height
    # Heights of the ink classes above z-min (--ink classify, --class): walls and columns go to height_m.
    furniture_height_m: Annotated[float, Field(gt=0, le=1000.0)] = 0.8
    machine_height_m: Annotated[float, Field(gt=0, le=1000.0)] = 2.0
    sill_m: Annotated[float, Field(gt=0, le=1000.0)] = 0.9  # windows: wall below the sill ...
    head_m: Annotated[float, Field(gt=0, le=1000.0)] = 2.1  # ... and above the head

    @model_validator(mode="after")
    def _check(self) -> Extrusion:
        if self.height_m <= self.z_min_m:
            raise ValueError(f"height ({self.height_m:g} m) must be above z-min ({self.z_min_m:g} m)")
        if self.head_m <= self.sill_m:
            raise ValueError(f"a window's head ({self.head_m:g} m) must be above its sill ({self.sill_m:g} m)")
        return self


class Output(_Section):
    """The PCD file's encoding and fields."""

    format: PcdEncoding = PcdEncoding.BINARY
    intensity: float | None = None


class MergeStep(_Section):
    """A scan merged into the map at a fixed pose (found once by registration, then replayed exactly)."""

    scan: Path
    scan_sha256: str | None = None
    units: LengthUnit = LengthUnit.M
    up: UpAxis = UpAxis.Z
    T_map_scan: list[list[float]]
    replace_footprint: bool = False
    keyframe_radius_m: Annotated[float, Field(gt=0)] | None = None
    mesh_seed: Annotated[int, Field(ge=0)] = 0

    @model_validator(mode="after")
    def _check(self) -> MergeStep:
        if len(self.T_map_scan) != 4 or any(len(row) != 4 for row in self.T_map_scan):
            raise ValueError("T_map_scan must be a 4x4 matrix")
        return self


class UpdateStep(_Section):
    """A change of the map made after it was built: inside a region (a polygon in map metres), remove
    everything, rebuild from an updated drawing, or insert a scan; or (``merge``) merge a scan anywhere."""

    action: UpdateAction
    region_m: list[tuple[float, float]] | None = None
    drawing: Path | None = None
    drawing_sha256: str | None = None
    scan: MergeStep | None = None

    @model_validator(mode="after")
    def _check(self) -> UpdateStep:
        act = self.action
        if act is not UpdateAction.MERGE and (self.region_m is None or len(self.region_m) < 3):
            raise ValueError(f"a {act.value} update needs a region of three or more corners")
        if act is UpdateAction.DRAWING and self.drawing is None:
            raise ValueError("a drawing update needs the updated drawing")
        if act in (UpdateAction.SCAN, UpdateAction.MERGE) and self.scan is None:
            raise ValueError(f"a {act.value} update needs its scan")
        return self


class BuildRecipe(_Section):
    """Everything that decides a map. ``drawing`` is relative to the recipe file's folder when loaded."""

    version: int = RECIPE_VERSION
    drawing: Path
    drawing_sha256: str | None = None
    preprocess: Preprocess = Preprocess()
    scale: Scale
    sampling: Sampling = Sampling()
    extrusion: Extrusion = Extrusion()
    output: Output = Output()
    source: Source = Source()
    merges: list[MergeStep] = []
    updates: list[UpdateStep] = []

    @model_validator(mode="before")
    @classmethod
    def _scale_given(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("scale") is None:
            return {**data, "scale": {}}  # so that the error says how to give a scale
        return data

    @model_validator(mode="after")
    def _scale_for_kind(self) -> BuildRecipe:
        kind = drawing_kind(self.drawing)
        self.scale.check_for(kind)
        if self.preprocess.occupied_inside is not InsideClass.WALLS and kind is not DrawingKind.OCCUPANCY:
            raise ValueError(f"--occupied-inside {self.preprocess.occupied_inside.value} goes with an occupancy map "
                             f"(its map.yaml), not with a drawing ({kind.value}): a drawing's classes come from --ink "
                             "classify or --class NAME=#RRGGBB")  # fmt: skip
        return self

    @field_validator("version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != RECIPE_VERSION:
            raise ValueError(f"recipe version {v} is not supported (expected {RECIPE_VERSION})")
        return v

    @classmethod
    def create(cls, drawing: str | Path, **options: Any) -> BuildRecipe:
        """A recipe from flat keyword options, each the name of a field of one section
        (``gap_m=0.4, metres_per_pixel=0.02, walls="outline", height_m=3`` ...). A ``threshold`` without a
        ``binarization`` means fixed binarization at that threshold."""
        top, sections = _split_options(options)
        # Options are flat (the command line's, or keywords): errors name the option, not its recipe section.
        return validated(cls, {"drawing": Path(drawing), **top, **{k: v for k, v in sections.items() if v}}, skip=1)

    def with_options(self, **options: Any) -> BuildRecipe:
        """This recipe with some flat options changed (as :meth:`create` takes them), validated again."""
        top, sections = _split_options(options)
        return revised(self, "", **top, **{k: v for k, v in sections.items() if v})

    def to_yaml_dict(self) -> dict[str, Any]:
        """Plain data (lists, str, numbers) for YAML."""
        return dict(self.model_dump(mode="json"))


_SECTIONS: dict[str, type[_Section]] = {
    "preprocess": Preprocess,
    "scale": Scale,
    "sampling": Sampling,
    "extrusion": Extrusion,
    "output": Output,
    "source": Source,
}
_FIELD_OWNER = {f: name for name, model in _SECTIONS.items() for f in model.model_fields}


def _split_options(options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Flat options as top-level fields and the fields of each section."""
    sections: dict[str, dict[str, Any]] = {name: {} for name in _SECTIONS}
    top: dict[str, Any] = {}
    for key, value in options.items():
        if key in ("drawing", "drawing_sha256", "version"):
            top[key] = value
            continue
        owner = _FIELD_OWNER.get(key)
        if owner is None:
            raise ParameterError(f"unknown build option {key!r}; expected one of {', '.join(sorted(_FIELD_OWNER))}")
        sections[owner][key] = value
    pre = sections["preprocess"]
    if pre.get("threshold") is not None and pre.get("binarization") is None:
        pre["binarization"] = Binarization.FIXED  # a threshold given alone means fixed binarization
    return top, sections


def load_recipe(path: str | Path) -> BuildRecipe:
    """Read a recipe YAML (a bare recipe, or the ``map.yaml`` written beside a map, under ``recipe:``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"recipe not found: {path}")
    data = read_yaml(path)
    if isinstance(data, dict) and "recipe" in data:
        data = data["recipe"]
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a recipe mapping, got {type(data).__name__}")
    recipe = validated(BuildRecipe, data, INVALID)
    return resolve_paths(recipe, path.parent)


def resolve_paths(recipe: BuildRecipe, folder: Path) -> BuildRecipe:
    """The recipe with its relative paths (drawing, scans, updated drawings) taken relative to ``folder``."""

    def fix(p: Path) -> Path:
        return p if p.is_absolute() else folder / p

    def fix_merge(m: MergeStep) -> dict[str, Any]:
        return {**m.model_dump(), "scan": fix(m.scan)}

    updates = [
        {**u.model_dump(), "drawing": fix(u.drawing) if u.drawing is not None else None,
         "scan": fix_merge(u.scan) if u.scan is not None else None}
        for u in recipe.updates
    ]  # fmt: skip
    return revised(recipe, INVALID, drawing=fix(recipe.drawing), merges=[fix_merge(m) for m in recipe.merges],
                   updates=updates)  # fmt: skip


def recipe_from(drawing: str | Path | None = None, recipe: str | Path | None = None, **options: Any) -> BuildRecipe:
    """The recipe of a build: from a drawing and flat options (as :meth:`BuildRecipe.create` takes them), or
    from a recipe file with the options given beside it overriding its values (a drawing given too replaces the
    recipe's, and its recorded hash). Options that are ``None`` count as not given."""
    given = {k: v for k, v in options.items() if v is not None}
    if recipe is None:
        if drawing is None:
            raise ParameterError("expected a DRAWING (or --recipe map.yaml), got neither")
        return BuildRecipe.create(drawing, **given)
    base = load_recipe(recipe)
    if drawing is not None:
        given = {**given, "drawing": Path(drawing), "drawing_sha256": None}
    return base.with_options(**given) if given else base
