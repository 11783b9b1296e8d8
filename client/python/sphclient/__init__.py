"""sphclient: a Python client of sphd, the WCSPH simulation service (sph.v1).

    import sphclient
    client = sphclient.connect("127.0.0.1:50051")
    with client.create_session("scenes/dam_break_2d.json") as s:
        s.step(until_time=0.1)
        for frame in s.stream(every_time=0.05, until_time=0.5):
            print(frame.time, frame.position.shape)

docs/python_client.md is the guide; proto/sph/v1/simulation_service.proto the contract.
"""
from .client import (Client, FrameStream, Session, connect, frame_options, load_scene,
                     scene_to_dict, surface_request)
from .errors import (AlreadyExists, DeadlineExceeded, FailedPrecondition, InvalidArgument,
                     NotFound, ResourceExhausted, SphError, Unauthenticated, Unavailable)
from .frames import Frame, FrameAssembler, FrameError, Probes, Surface, decode_frame


def plot_frame(frame, **kwargs):
    """plot.plot_frame: matplotlib is imported only when a frame is drawn."""
    from .plot import plot_frame as plot
    return plot(frame, **kwargs)


__all__ = [
    "AlreadyExists", "Client", "DeadlineExceeded", "FailedPrecondition", "Frame",
    "FrameAssembler", "FrameError", "FrameStream", "InvalidArgument", "NotFound", "Probes",
    "ResourceExhausted", "Session", "SphError", "Surface", "Unauthenticated", "Unavailable",
    "connect", "decode_frame", "frame_options", "load_scene", "plot_frame", "scene_to_dict",
    "surface_request",
]
