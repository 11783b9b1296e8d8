"""Runs one scene as a session on the suite's sphd and classifies what happened.

`run_session` is shared by the reference cases and the stability matrix: create, step to the
end time in chunks (StepSession until_time), feed a series source after every chunk, take a final
frame, delete. It never raises for what a simulation or the server does; the outcome says it:

  ok / stable   reached the end time (the caller judges stability from the final frame)
  diverged      the session's Diagnosis (check, step, time, particle, message)
  rejected      CreateSession refused the scene (status code and message)
  crash         the server process died (the caller restarts it)
  hang          the run passed its wall-clock deadline
  nan           a NaN or Inf in the final frame
  error         any other RPC failure (code and message)
"""
import time
from dataclasses import dataclass, field

import numpy as np

from measure import NonFiniteFrame, Series


@dataclass
class SessionResult:
    outcome: str
    detail: str = ""                 # diagnosis or status, one line
    num_fluid: int = 0
    num_solid: int = 0
    steps: int = 0
    sim_time: float = 0.0
    wall_seconds: float = 0.0        # sum of StepSessionResponse.wall_seconds
    client_seconds: float = 0.0      # create to final frame, as the client saw it
    series: Series = field(default_factory=Series)
    frame: dict = field(default_factory=dict)   # "position", "velocity", "pressure", "density"
    session: object = None           # the created sph.v1.Session
    last_diag: object = None


def diagnosis_text(server, d):
    check = server.pb.DivergenceCheck.Name(d.check).replace("DIVERGENCE_CHECK_", "")
    return f"{check} at step {d.step}, t = {d.time:.6g} s, particle {d.particle}: {d.message}"


def run_session(server, scene, until_time, sample_dt, source=None, probes=(), deadline_s=600.0):
    """Runs `scene` (JSON-format dict) to `until_time`, sampling every `sample_dt` s of simulated
    time. With a `source` (measure.FrameSource/ProbeSource) its probes are recorded."""
    grpc, pb = server.grpc, server.pb
    res = SessionResult("error")
    t_start = time.monotonic()
    if source is not None:
        scene = source.scene(scene, list(probes))
    name = None

    def classify(e):
        if not server.alive():
            res.outcome = "crash"
            res.detail = f"sphd died ({e.code().name}: {e.details()})"
        elif e.code() == grpc.StatusCode.DEADLINE_EXCEEDED:
            res.outcome = "hang"
            res.detail = f"no end after {deadline_s:g} s wall (t = {res.sim_time:.6g} s, {res.steps} steps)"
        else:
            res.outcome = "error"
            res.detail = f"{e.code().name}: {e.details()}"

    try:
        try:
            session = server.stub.CreateSession(
                pb.CreateSessionRequest(scene=server.scene_from_dict(scene)), timeout=120).session
        except grpc.RpcError as e:
            classify(e)
            if res.outcome == "error":
                res.outcome, res.detail = "rejected", f"{e.code().name}: {e.details()}"
            return res
        name = session.name
        res.session = session
        res.num_fluid, res.num_solid = session.facts.num_fluid, session.facts.num_solid
        if source is not None:
            source.start(session)
            res.series = source.series
        res.series.add_diag(session.diagnostics)
        k = 0
        while res.sim_time < until_time * (1 - 1e-12):
            target = min(until_time, (k + 1) * sample_dt)
            left = deadline_s - (time.monotonic() - t_start)
            if left <= 0:
                res.outcome = "hang"
                res.detail = f"no end after {deadline_s:g} s wall (t = {res.sim_time:.6g} s, {res.steps} steps)"
                return res
            reply = server.stub.StepSession(pb.StepSessionRequest(name=name, until_time=target), timeout=left)
            res.wall_seconds += reply.wall_seconds
            res.steps += reply.steps_taken
            res.sim_time = reply.diagnostics.time
            res.last_diag = reply.diagnostics
            if reply.state == pb.SESSION_STATE_DIVERGED:
                res.outcome, res.detail = "diverged", diagnosis_text(server, reply.diagnosis)
                return res
            if source is not None:
                source.after_chunk(reply)
            res.series.add_diag(reply.diagnostics)
            if not reply.truncated:
                k += 1
        _, arrays = server.get_frame(name, [pb.FIELD_POSITION, pb.FIELD_VELOCITY, pb.FIELD_PRESSURE,
                                            pb.FIELD_DENSITY])
        res.frame = {"position": arrays[pb.FIELD_POSITION], "velocity": arrays[pb.FIELD_VELOCITY],
                     "pressure": arrays[pb.FIELD_PRESSURE][:, 0], "density": arrays[pb.FIELD_DENSITY][:, 0]}
        bad = [k for k, a in res.frame.items() if not np.all(np.isfinite(a))]
        if bad:
            res.outcome, res.detail = "nan", f"non-finite {', '.join(bad)} in the final frame"
            return res
        res.outcome = "ok"
        return res
    except grpc.RpcError as e:
        classify(e)
        return res
    except NonFiniteFrame as e:
        res.outcome, res.detail = "nan", str(e)
        return res
    finally:
        res.client_seconds = time.monotonic() - t_start
        if name is not None and server.alive():
            try:
                server.stub.DeleteSession(pb.DeleteSessionRequest(name=name), timeout=30)
            except grpc.RpcError:
                pass
