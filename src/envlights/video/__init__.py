"""HDR video in: frame sources (folders of HDR frames, video files, cameras, synthetic sequences) and fish-eye
camera calibration. Every source is a :class:`FrameSource`: an iterator of :class:`Frame` objects;
:func:`open_source` makes the one a command-line SOURCE names.

- :class:`FolderSource` -- HDR images (EXR, HDR, PFM) of a folder or glob, natural name order;
- :class:`VideoSource` -- a video file through PyAV, decoded to linear light (PQ, HLG, sRGB, BT.709, ...);
- :class:`CameraSource` -- a camera through OpenCV, optionally bracketed and merged to HDR (Debevec);
- :class:`SyntheticSource` -- sequences made from a real map (static, turn, moving-light, lamp, crossfade);
- :class:`ChangeSource` -- lasting changes made from a real map (sun-crossing, hand-held, person, lamp-switch, pan);
- calibration: :func:`find_image_circle`, :class:`Calibration` files, :func:`calibrate_response`,
  :func:`merge_exposures`, :func:`scale_from_luminance`; a dual fish-eye's circles and lens rotation
  (:func:`calibrate_dual`);
- :class:`PreviewWriter` -- a video of the frames with their lights drawn over them.
"""
from ._calibration import (FIELDS, Calibration, calibrate_response, check_response, find_image_circle,
                           load_calibration, merge_exposures, parse_calibration, save_calibration,
                           scale_from_luminance)
from ._camera import CameraSource
from ._changes import CHANGE_SCENES, ChangeSource
from ._dualcal import DualCalibration, calibrate_dual, find_circles
from ._common import ON_ERROR, FrameMaker, natural_key
from ._file import VideoSource
from ._folder import FolderSource, list_frames
from ._open import open_source
from ._preview import PreviewWriter, pick_codec
from ._rig import FILLS, RigSource, brightness_offset, load_rig
from ._source import Frame, FrameSource
from ._synthetic import SCENES, SyntheticSource, camera_noise
from ._synthetic_spec import parse_synthetic
from ._transfer import PRIMARIES, TRANSFERS, to_linear, ycbcr_to_rgb


__all__ = ["list_frames", "pick_codec", "Frame", "FrameSource", "open_source", "FolderSource", "VideoSource", "CameraSource", "SyntheticSource",
           "SCENES", "parse_synthetic", "ChangeSource", "CHANGE_SCENES", "PreviewWriter", "FrameMaker", "ON_ERROR", "natural_key", "Calibration",
           "FIELDS", "load_calibration", "save_calibration", "parse_calibration", "check_response",
           "find_image_circle", "calibrate_response", "merge_exposures", "scale_from_luminance", "TRANSFERS",
           "PRIMARIES", "to_linear", "ycbcr_to_rgb", "calibrate_dual", "find_circles", "DualCalibration",
           "RigSource", "load_rig", "brightness_offset", "FILLS", "camera_noise"]
