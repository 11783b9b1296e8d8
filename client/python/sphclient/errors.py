"""sphd's gRPC statuses as Python exceptions (docs/service.md, "Errors").

Every call of the client raises SphError (or a subclass named for its status code) carrying the
gRPC status code, the server's message and, for INVALID_ARGUMENT, the field path the message
starts with ("fluid.equation_of_state.tait.sound_speed: must be >= 0 ..." -> field
"fluid.equation_of_state.tait.sound_speed").
"""
import re

import grpc

# A field path as sphd writes it at the start of an INVALID_ARGUMENT message: names joined by
# dots, each maybe indexed ("probes[2].kind.pressure.point", "frame.fields[1]").
_FIELD_PATH = re.compile(r"^([A-Za-z_]\w*(?:\[\d+\])?(?:\.[A-Za-z_]\w*(?:\[\d+\])?)*): ")


class SphError(Exception):
    """A call sphd (or gRPC) refused.

    code:    grpc.StatusCode
    message: the status message
    field:   the offending field's path where the server names one (INVALID_ARGUMENT), else None
    """

    def __init__(self, code, message, field=None, hint=None):
        self.code = code
        self.message = message
        self.field = field
        text = f"{code.name}: {message}"
        super().__init__(f"{text} ({hint})" if hint else text)


class InvalidArgument(SphError):
    """A bad scene or request; .field names the field."""


class NotFound(SphError):
    """No such session."""


class AlreadyExists(SphError):
    """The session_id is in use."""


class FailedPrecondition(SphError):
    """E.g. stepping a diverged session (the message holds the diagnosis)."""


class ResourceExhausted(SphError):
    """A server limit (the message names it)."""


class Unauthenticated(SphError):
    """A missing or wrong token."""


class Unavailable(SphError):
    """No server at the address, or it is shutting down."""


class DeadlineExceeded(SphError):
    """The call's timeout passed."""


_BY_CODE = {
    grpc.StatusCode.INVALID_ARGUMENT: InvalidArgument,
    grpc.StatusCode.NOT_FOUND: NotFound,
    grpc.StatusCode.ALREADY_EXISTS: AlreadyExists,
    grpc.StatusCode.FAILED_PRECONDITION: FailedPrecondition,
    grpc.StatusCode.RESOURCE_EXHAUSTED: ResourceExhausted,
    grpc.StatusCode.UNAUTHENTICATED: Unauthenticated,
    grpc.StatusCode.UNAVAILABLE: Unavailable,
    grpc.StatusCode.DEADLINE_EXCEEDED: DeadlineExceeded,
}


def field_of(code, message):
    """The field path an INVALID_ARGUMENT message starts with, or None."""
    if code != grpc.StatusCode.INVALID_ARGUMENT:
        return None
    m = _FIELD_PATH.match(message or "")
    return m.group(1) if m else None


def from_rpc_error(e, address=None):
    """The SphError for a grpc.RpcError (a call's failure as grpc raises it)."""
    code, message = e.code(), e.details() or ""
    hint = None
    if code == grpc.StatusCode.UNAVAILABLE and address and "connect" in message:
        hint = f"is sphd running and listening on {address}? give it as HOST:PORT"
    return _BY_CODE.get(code, SphError)(code, message, field_of(code, message), hint)
