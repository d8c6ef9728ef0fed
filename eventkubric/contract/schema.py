"""Every group, dataset and attribute of a sample file with its dtype, shape and units: the one definition
that writers, readers and the validator share (docs/design.md, "The sample file").

Writers and readers take key names, leaf names and dtypes from the `Field` constants here, and attribute
names from `ATTR`, so a name is typed once. Shapes use symbols: T frames, H height, W width, E events, M milliseconds, N tracks, K objects.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import SimpleNamespace
from typing import Any

import h5py
import numpy as np

# 2: annotations quantised (ENCODINGS), events in millisecond blocks (EVENT_BLOCK_FIELDS); 3: annotations
# stored as differences to their left neighbour, rgb derived from radiance where both are kept (RGB_DERIVED);
# 4: events in 32-ms blocks with each pixel's run coded against its previous event (EVENT_RUN_FIELDS)
FORMAT_VERSION = 4
READABLE_VERSIONS = (1, 2, 3, 4)  # every reader decodes each; gen writes FORMAT_VERSION

EVENTS, FRAMES, TRACKS, CAMERA, OBJECTS = GROUPS = ("events", "frames", "tracks", "camera", "objects")


@dataclass(frozen=True)
class Field:
    """One dataset of the sample file: `group/name`, its dtype, symbolic shape and units."""

    key: str
    dtype: str  # numpy dtype string, or "str" for variable-length strings
    shape: tuple[str | int, ...]
    units: str
    optional: bool = False  # not required: a frames/* annotation (kept when in output.annotations), events/noise
    fill: float = 0  # fill value of a frame dataset: what a pixel holds where nothing was written

    @property
    def group(self) -> str:
        return self.key.split("/", 1)[0]

    @property
    def name(self) -> str:
        """The dataset's name inside its group."""
        return self.key.split("/", 1)[1]

    @property
    def h5_dtype(self) -> Any:
        """The dtype to hand h5py (variable-length UTF-8 for "str")."""
        return h5py.string_dtype() if self.dtype == "str" else np.dtype(self.dtype)

    def frame_shape(self, height: int, width: int) -> tuple[int, ...]:
        """Shape of one frame of a [T, H, W, ...] dataset."""
        return tuple({"H": height, "W": width}.get(s, s) for s in self.shape[1:])


@dataclass(frozen=True)
class Attr:
    """One attribute of the sample file (of the file itself unless a group is named)."""

    name: str
    kind: str  # "int", "float", "str" or "json"
    units: str
    required: bool = True  # checked by the validator; optional ones are written by the pipeline only


EVENT_X = Field("events/x", "u2", ("E",), "px, column of the pixel centre")
EVENT_Y = Field("events/y", "u2", ("E",), "px, row of the pixel centre")
EVENT_T = Field("events/t", "i8", ("E",), "us from the sample start, non-decreasing")
EVENT_P = Field("events/p", "i1", ("E",), "polarity, +1 or -1")
EVENT_NOISE = Field("events/noise", "bool", ("E",), "true: a noise event (shot noise, hot pixel); written "
                    "only when the sensor makes such noise", optional=True)
MS_TO_IDX = Field("events/ms_to_idx", "u8", ("M",), "index of the first event with t >= m*1000 us")
FRAME_TIMESTAMPS = Field("frames/timestamps", "i8", ("T",), "us, round(k*1e6/fps)")
RGB = Field("frames/rgb", "u1", ("T", "H", "W", 3), "sRGB, 0..255")
RADIANCE = Field("frames/radiance", "f2", ("T", "H", "W", 3), "linear radiance", optional=True)
DEPTH = Field("frames/depth", "f4", ("T", "H", "W"), "m, Euclidean distance to the camera centre; inf: none",
              optional=True, fill=np.inf)
SEGMENTATION = Field("frames/segmentation", "u2", ("T", "H", "W"), "0 background, k: objects row k-1",
                     optional=True)
NORMALS = Field("frames/normals", "f2", ("T", "H", "W", 3), "world-space unit normal", optional=True)
OBJECT_COORDINATES = Field("frames/object_coordinates", "f2", ("T", "H", "W", 3),
                           "object space, scaled into the object's bounding box", optional=True)
FORWARD_FLOW = Field("frames/forward_flow", "f4", ("T", "H", "W", 2), "px (dx, dy) to the next frame",
                     optional=True)
BACKWARD_FLOW = Field("frames/backward_flow", "f4", ("T", "H", "W", 2), "px (dx, dy) to the previous frame",
                      optional=True)
TRACK_POINTS = Field("tracks/points", "f4", ("N", "T", 2), "px (x, y), pixel centres at integers")
TRACK_VISIBLE = Field("tracks/visible", "bool", ("N", "T"), "true where the point is seen")
TRACK_QUERIES = Field("tracks/queries", "f4", ("N", 3), "(frame, x px, y px)")
TRACK_SEGMENT = Field("tracks/segment", "u2", ("N",), "segmentation id the point lies on")
CAMERA_K = Field("camera/K", "f8", (3, 3), "px, pinhole intrinsics")
CAMERA_POSES = Field("camera/poses", "f8", ("T", 4, 4), "camera-to-world, OpenCV axes, m")
OBJECT_ASSET_ID = Field("objects/asset_id", "str", ("K",), "asset name")
OBJECT_POSES = Field("objects/poses", "f8", ("K", "T", 4, 4), "world-from-object, m")
OBJECT_IS_DYNAMIC = Field("objects/is_dynamic", "bool", ("K",), "thrown (true) or static")
OBJECT_SCALE = Field("objects/scale", "f4", ("K",), "scale factor of the asset")

EVENT_FIELDS = (EVENT_X, EVENT_Y, EVENT_T, EVENT_P)  # the event record, in its order (stored so in format 1)
# Format 2 and 3 store the events of each millisecond m (ms_to_idx[m] up to ms_to_idx[m+1]) sorted by pixel
# index y*W+x (stable), as two streams; format 4 does so per 32 milliseconds and codes each event against the
# previous one of its pixel; decoding sorts each block back by time (eventkubric.contract.event_codec).
EVENT_PIXEL_STEP = Field("events/pixel_step", "u4", ("E",),
                         "2*(pixel index - the previous event's in its block; the first: the index) + polarity "
                         "bit (1 if +1; format 4: XOR the previous event's when that lies 0-2 indices before)")
EVENT_T_IN_MS = Field("events/t_in_ms", "u2", ("E",), "us since the start of the event's millisecond, 0..999")
EVENT_T_STEP = Field("events/t_step", "u2", ("E",),
                     "us since the previous event of the same pixel in its 32-ms block; the pixel's first: "
                     "since the block's start")
EVENT_BLOCK_FIELDS = (EVENT_PIXEL_STEP, EVENT_T_IN_MS)  # formats 2 and 3
EVENT_RUN_FIELDS = (EVENT_PIXEL_STEP, EVENT_T_STEP)  # format 4
FRAME_PASSES = (RGB, RADIANCE, DEPTH, SEGMENTATION, NORMALS, OBJECT_COORDINATES, FORWARD_FLOW, BACKWARD_FLOW)
FIELDS: dict[str, Field] = {f.key: f for f in (
    *EVENT_FIELDS, EVENT_NOISE, MS_TO_IDX, FRAME_TIMESTAMPS, *FRAME_PASSES, TRACK_POINTS, TRACK_VISIBLE, TRACK_QUERIES,
    TRACK_SEGMENT, CAMERA_K, CAMERA_POSES, OBJECT_ASSET_ID, OBJECT_POSES, OBJECT_IS_DYNAMIC, OBJECT_SCALE)}

ANNOTATIONS = tuple(f.name for f in FRAME_PASSES if f.optional)  # the frames/* a config may drop
# Named sets for output.annotations; "tracker": none of the optional ones, so a sample holds events, tracks,
# rgb, camera and objects: what the loader, its ETAP protocol and `export-etap` read for tracker training.
PROFILES: dict[str, tuple[str, ...]] = {"all": ANNOTATIONS, "tracker": ()}


@dataclass(frozen=True)
class Encoding:
    """How format 2 stores a frames/* annotation: `codec` into `dtype`, decoded as value = stored * scale.

    "linear": round(value / scale) as an integer, max absolute error scale/2 (in the field's units);
    "float16": a cast, max relative error 2**-11; "integer": the value itself (lossless);
    "srgb_of_radiance" (rgb only): nothing stored, the sRGB curve of the decoded radiance beside it.
    `predictor` "left": each pixel stored as the difference of its integer (for float16: its bits, in an
    order-preserving map) to its left neighbour's, modulo the integer's range: lossless, and edges aside
    mostly near zero, which zstd stores in few bits. The `encoding` attr names both ("float16+left"), so
    a reader that knows only the codec refuses it. `bitshuffle`: Blosc's bit shuffle instead of the byte
    shuffle. Chosen by measurement (docs/data.md, "Storage")."""

    codec: str
    dtype: str
    scale: float = 1.0
    max_error: float = 0.0
    error_units: str = ""
    bitshuffle: bool = False
    predictor: str = ""

    @property
    def name(self) -> str:
        """The `encoding` attr: the codec, and the predictor after a '+'."""
        return f"{self.codec}+{self.predictor}" if self.predictor else self.codec


FLOW_STEP_PX = 1 / 64  # max error 1/128 px; bit-shuffled int32 (range +-33 Mpx) is as small as int16
_FLOAT16 = {"max_error": 2.0 ** -11, "error_units": "relative"}
_FLOW = {"scale": FLOW_STEP_PX, "max_error": FLOW_STEP_PX / 2, "error_units": "px"}
ENCODINGS_V2: dict[str, Encoding] = {
    DEPTH.key: Encoding("float16", "f2", **_FLOAT16),
    FORWARD_FLOW.key: Encoding("linear", "i4", **_FLOW, bitshuffle=True),
    BACKWARD_FLOW.key: Encoding("linear", "i4", **_FLOW, bitshuffle=True),
}
ENCODINGS: dict[str, Encoding] = {  # format 3
    DEPTH.key: Encoding("float16", "u2", **_FLOAT16, predictor="left"),
    NORMALS.key: Encoding("float16", "u2", **_FLOAT16, predictor="left"),
    OBJECT_COORDINATES.key: Encoding("float16", "u2", **_FLOAT16, predictor="left"),
    FORWARD_FLOW.key: Encoding("linear", "i4", **_FLOW, predictor="left"),
    BACKWARD_FLOW.key: Encoding("linear", "i4", **_FLOW, predictor="left"),
    RGB.key: Encoding("integer", "u1", predictor="left"),  # where radiance is not kept: RGB_DERIVED beside it
}
# rgb where radiance is kept (format 3): an empty dataset (no chunk stored) whose frames are the sRGB curve of
# the stored radiance, as the render makes them (render.passes.beauty_frame: from the float16 radiance).
RGB_DERIVED = Encoding("srgb_of_radiance", "u1", max_error=1.0, error_units="sRGB level")
ENCODINGS_BY_VERSION = {2: ENCODINGS_V2, 3: ENCODINGS, 4: ENCODINGS}
ENCODING_ATTRS = ("encoding", "scale", "offset", "max_error", "error_units")  # attrs of an encoded dataset

RECORDING = "recording"  # attr `kind` of a sample imported from a real camera: events only (RECORDING_ATTRS)
ATTR_SPECS: tuple[Attr, ...] = (
    Attr("format_version", "int", f"sample-file format, {FORMAT_VERSION}"),
    Attr("eventkubric_version", "str", "package version that wrote the file"),
    Attr("index", "int", "sample index in the dataset"),
    Attr("seed", "int", "seed the sample was made from"),
    Attr("split", "str", "train, val or test"),
    Attr("config", "json", "the settings: Config.to_dict() with the Runtime keys in their sections"),
    Attr("fps", "float", "Hz"),
    Attr("num_frames", "int", "frames"),
    Attr("width", "int", "px"),
    Attr("height", "int", "px"),
    Attr("camera_motion", "str", "linear or panning"),
    Attr("contrast_threshold_pos", "float", "log intensity"),
    Attr("contrast_threshold_neg", "float", "log intensity"),
    Attr("dataset_seed", "int", "the dataset's seed", required=False),
    Attr("attempt", "int", "retry number the seed belongs to", required=False),
    Attr("num_events", "int", "events; also an attr of the events group", required=False),
    Attr("stored_bytes", "json", "bytes on disk per group", required=False),
    Attr("timings", "json", "s per stage", required=False),
    Attr("content_sha256", "json", "digest per dataset", required=False),
    Attr("sensor_parameters", "json", "the sample's drawn sensor parameters (events.randomize on)", required=False),
    Attr("num_noise_events", "int", "events flagged in events/noise; also an attr of the events group",
         required=False),
    Attr("camera_clearance", "float", "m, nearest the camera centre comes to an object at a rendered frame",
         required=False),
    Attr("motion_capped_intervals", "int", "frame intervals where the sub-frame cap left steps above "
         "upsample.max_motion_px", required=False),
    Attr("motion_excess_fraction", "float", "share of pixels, over all intervals, stepping more than "
         "upsample.max_motion_px between consecutive upsampled frames", required=False),
    Attr("motion_max_step_px", "float", "px, largest step of a pixel between consecutive upsampled frames",
         required=False),
    Attr("kind", "str", f"'{RECORDING}': an imported real recording (events only); absent: a generated sample",
         required=False),
    Attr("source", "json", "a recording's origin: file name, sha256, format, reader, header, where its sensor "
         "size came from", required=False),
    Attr("time_origin_us", "int", "us on the recording's own clock of t = 0 (its first event)", required=False),
)
ATTRS = tuple(a.name for a in ATTR_SPECS if a.required)
# What a recording holds instead: no frames, tracks, camera or objects, and fps/num_frames only as the clock
# that preview and the loader step through (contract.recording.frame_times).
RECORDING_ATTRS = ("format_version", "eventkubric_version", "kind", "width", "height", "fps", "num_frames",
                   "source", "time_origin_us")
EVENTS_WIDTH_ATTR = "width"  # format 2: attr of the events group, px; pixel index = y * width + x
ATTR = SimpleNamespace(**{a.name: a.name for a in ATTR_SPECS})  # attr names: h5.attrs[ATTR.fps]; a typo raises


def stored_fields(version: int) -> dict[str, Field]:
    """The datasets a file of format `version` holds, with their stored dtypes (FIELDS is the decoded view)."""
    if version == 1:
        return FIELDS
    encodings = ENCODINGS_BY_VERSION[version]
    fields = {key: replace(f, dtype=encodings[key].dtype) if key in encodings else f
              for key, f in FIELDS.items() if f not in EVENT_FIELDS}
    return {**fields, **{f.key: f for f in (EVENT_BLOCK_FIELDS if version < 4 else EVENT_RUN_FIELDS)}}


def annotation_key(name: str) -> str:
    """The dataset key of a `frames/*` annotation named in output.annotations."""
    return f"{FRAMES}/{name}"


def dtype_matches(actual: np.dtype, expected: str) -> bool:
    """True when an h5py dataset dtype is the contract dtype (strings: any variable or fixed string)."""
    if expected == "str":
        return actual.kind in ("S", "U", "O")
    return np.dtype(actual) == np.dtype(expected)


def shape_problem(actual: tuple[int, ...], expected: tuple[str | int, ...], sizes: dict[str, int]) -> str | None:
    """Bind shape symbols in `sizes` (first use fixes them); return a message if the shape disagrees."""
    if len(actual) != len(expected):
        return f"has {len(actual)} dimensions {actual}, expected {len(expected)} {expected}"
    for got, want in zip(actual, expected):
        if isinstance(want, int):
            if got != want:
                return f"shape {actual} does not match {expected}"
        elif sizes.setdefault(want, got) != got:
            return f"shape {actual} disagrees with {want}={sizes[want]} seen elsewhere"
    return None
