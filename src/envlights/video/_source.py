"""The one interface of every frame source: an iterator of timestamped environment-map frames."""
from __future__ import annotations

from dataclasses import dataclass

from ..maps import EnvMap


@dataclass
class Frame:
    """One frame of an HDR video of the surroundings.

    Attributes
    ----------
    index : int
        Frame number, 0 for the first frame the source yields.
    time : float
        Timestamp in seconds from the start of the stream.
    envmap : EnvMap
        The frame as an environment map (linear radiance, its projection and rotation). Frames of one source share
        one geometry (size, projection, rotation), so ``Sampler.update`` and ``EnvMap.with_rgb`` caches hold.
    name : str
        Where the frame came from (a file name, ``'camera:0#17'``, ``'synthetic:turn#3'``), for messages.
    """

    index: int
    time: float
    envmap: EnvMap
    name: str = ""


class FrameSource:
    """Base of the frame sources: iterate to get :class:`Frame` objects; use as a context manager to release it.

    Subclasses implement :meth:`__iter__` and set :attr:`fps` (frames per second, float) and :attr:`name`;
    :attr:`length` is the number of frames where known, else ``None`` (a live camera). :attr:`capture_start` is
    the capture time of the first frame (seconds) where the file says it, on the clock :attr:`capture_clock` names
    (``"timecode"``: time of day from a SMPTE timecode; ``"creation_time"``: POSIX seconds), else ``None``.
    """

    fps: float = 22.0
    name: str = "source"
    length: int | None = None
    capture_start: float | None = None
    capture_clock: str | None = None

    def __iter__(self):
        raise NotImplementedError

    def close(self) -> None:
        """Release files or devices (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
