//! The classes errors fall into, and each class's one gRPC code, HTTP status and OPC UA status.

use http::StatusCode;

/// The classes errors fall into; each has exactly one gRPC code and one HTTP status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorCode {
    InvalidArgument,
    NotFound,
    AlreadyExists,
    FailedPrecondition,
    Unavailable,
    ResourceExhausted,
    /// The disk is full: RESOURCE_EXHAUSTED (gRPC names a full file system under it), but not
    /// HTTP's 503 and its Retry-After, since waiting frees no space; 507 says what it is.
    StorageFull,
    DeadlineExceeded,
    Unauthenticated,
    PermissionDenied,
    /// Stored data is gone or damaged (an archived frame's file).
    DataLoss,
    Internal,
}

impl ErrorCode {
    pub fn grpc_code(self) -> tonic::Code {
        match self {
            ErrorCode::InvalidArgument => tonic::Code::InvalidArgument,
            ErrorCode::NotFound => tonic::Code::NotFound,
            ErrorCode::AlreadyExists => tonic::Code::AlreadyExists,
            ErrorCode::FailedPrecondition => tonic::Code::FailedPrecondition,
            ErrorCode::Unavailable => tonic::Code::Unavailable,
            ErrorCode::ResourceExhausted | ErrorCode::StorageFull => tonic::Code::ResourceExhausted,
            ErrorCode::DeadlineExceeded => tonic::Code::DeadlineExceeded,
            ErrorCode::Unauthenticated => tonic::Code::Unauthenticated,
            ErrorCode::PermissionDenied => tonic::Code::PermissionDenied,
            ErrorCode::DataLoss => tonic::Code::DataLoss,
            ErrorCode::Internal => tonic::Code::Internal,
        }
    }

    /// The canonical gRPC name ("INVALID_ARGUMENT"), used in HTTP error bodies too.
    pub fn name(self) -> &'static str {
        match self {
            ErrorCode::InvalidArgument => "INVALID_ARGUMENT",
            ErrorCode::NotFound => "NOT_FOUND",
            ErrorCode::AlreadyExists => "ALREADY_EXISTS",
            ErrorCode::FailedPrecondition => "FAILED_PRECONDITION",
            ErrorCode::Unavailable => "UNAVAILABLE",
            ErrorCode::ResourceExhausted | ErrorCode::StorageFull => "RESOURCE_EXHAUSTED",
            ErrorCode::DeadlineExceeded => "DEADLINE_EXCEEDED",
            ErrorCode::Unauthenticated => "UNAUTHENTICATED",
            ErrorCode::PermissionDenied => "PERMISSION_DENIED",
            ErrorCode::DataLoss => "DATA_LOSS",
            ErrorCode::Internal => "INTERNAL",
        }
    }

    /// The OPC UA status a refused method call answers with (OPC 10000-4 7.39).
    pub fn opcua_status(self) -> opcua::types::StatusCode {
        use opcua::types::StatusCode as Ua;
        match self {
            ErrorCode::InvalidArgument => Ua::BadInvalidArgument,
            ErrorCode::NotFound => Ua::BadNotFound,
            ErrorCode::AlreadyExists => Ua::BadEntryExists,
            ErrorCode::FailedPrecondition => Ua::BadInvalidState,
            ErrorCode::Unavailable => Ua::BadNoCommunication,
            ErrorCode::ResourceExhausted | ErrorCode::StorageFull => Ua::BadResourceUnavailable,
            ErrorCode::DeadlineExceeded => Ua::BadTimeout,
            ErrorCode::Unauthenticated => Ua::BadIdentityTokenRejected,
            ErrorCode::PermissionDenied => Ua::BadUserAccessDenied,
            ErrorCode::DataLoss => Ua::BadDataLost,
            ErrorCode::Internal => Ua::BadInternalError,
        }
    }

    pub fn http_status(self) -> StatusCode {
        match self {
            ErrorCode::InvalidArgument => StatusCode::BAD_REQUEST,
            ErrorCode::NotFound => StatusCode::NOT_FOUND,
            ErrorCode::AlreadyExists => StatusCode::CONFLICT,
            ErrorCode::FailedPrecondition => StatusCode::CONFLICT,
            ErrorCode::Unavailable => StatusCode::SERVICE_UNAVAILABLE,
            ErrorCode::ResourceExhausted => StatusCode::SERVICE_UNAVAILABLE,
            ErrorCode::StorageFull => StatusCode::INSUFFICIENT_STORAGE,
            ErrorCode::DeadlineExceeded => StatusCode::GATEWAY_TIMEOUT,
            ErrorCode::Unauthenticated => StatusCode::UNAUTHORIZED,
            ErrorCode::PermissionDenied => StatusCode::FORBIDDEN,
            // Not the generic 500: the body says which record, and the server is fine.
            ErrorCode::DataLoss => StatusCode::GONE,
            ErrorCode::Internal => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }
}
