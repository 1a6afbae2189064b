"""One exception type for every refusal: the gRPC code, the server's message and, for invalid
arguments, which fields were wrong and why (the server's google.rpc.BadRequest details)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

import grpc
from google.rpc import error_details_pb2
from grpc_status import rpc_status


@dataclass(frozen=True)
class FieldViolation:
    field: str
    description: str


@dataclass
class RovisError(Exception):
    """A call rovisd refused or could not answer."""

    code: grpc.StatusCode
    message: str
    violations: List[FieldViolation] = field(default_factory=list)

    def __str__(self) -> str:
        text = f"{self.code.name}: {self.message}"
        if self.violations:
            text += " (" + "; ".join(f"{v.field}: {v.description}" for v in self.violations) + ")"
        return text

    @property
    def fields(self) -> List[str]:
        """The names of the offending fields, e.g. ["roi.width"]."""
        return [violation.field for violation in self.violations]

    @classmethod
    def from_rpc(cls, error: grpc.RpcError) -> "RovisError":
        # Every error grpcio raises for a call is also a grpc.Call; anything else is unexpected.
        if not isinstance(error, grpc.Call):
            return cls(code=grpc.StatusCode.UNKNOWN, message=str(error))
        violations: List[FieldViolation] = []
        status = rpc_status.from_call(error)
        for detail in status.details if status is not None else []:
            if detail.Is(error_details_pb2.BadRequest.DESCRIPTOR):
                request = error_details_pb2.BadRequest()
                detail.Unpack(request)
                violations.extend(
                    FieldViolation(v.field, v.description) for v in request.field_violations
                )
        return cls(code=error.code(), message=error.details() or "", violations=violations)
