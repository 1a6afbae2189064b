//! The one table of who may call what: the least role each operation needs. Operations go by
//! the name of the gRPC method; an HTTP route names the method it mirrors (its entry in the
//! route table), an OPC UA method the one it calls, so the three protocols cannot disagree.

use crate::config::Role::{self, Admin, Engineer, Operator, Viewer};

/// Every operation and the least role that may call it. SECURITY.md shows this table; a test
/// keeps the two equal.
pub const TABLE: &[(&str, Role)] = &[
    // Reading what is configured and kept.
    ("ListCameras", Viewer),
    ("GetCalibration", Viewer),
    ("GetPanTilt", Viewer),
    ("DiscoverDevices", Viewer),
    ("ListFeatures", Viewer),
    ("GetFeature", Viewer),
    ("ListContainers", Viewer),
    ("GetContainer", Viewer),
    ("ListTemplates", Viewer),
    ("GetTemplate", Viewer),
    ("ListTasks", Viewer),
    ("ListStepKinds", Viewer),
    ("GetTask", Viewer),
    ("ListInspectionResults", Viewer),
    ("ListGoldenImages", Viewer),
    ("GetInspectionResult", Viewer),
    ("ListArchivedResults", Viewer),
    ("GetResultById", Viewer),
    ("GetResultListFiltered", Viewer),
    ("ListObjectExamples", Viewer),
    ("GetGroundTruth", Viewer),
    ("GetScene", Viewer),
    ("WatchScene", Viewer),
    ("ServerReflectionInfo", Viewer),
    ("Metrics", Viewer),
    ("OpenApi", Viewer),
    // Running the line: live view, inspection, the robot's vision calls, the head.
    ("GetFrame", Operator),
    ("StreamFrames", Operator),
    ("Inspect", Operator),
    ("MonitorInspections", Operator),
    ("Trigger", Operator),
    ("PrepareRecipe", Operator),
    ("ActivateRecipe", Operator),
    ("SegmentAndRecognize", Operator),
    ("DefineRoi", Operator),
    ("Reconstruct", Operator),
    ("TrackSegmentation", Operator),
    ("DetectContainer", Operator),
    ("CenterContainer", Operator),
    ("SetPanTilt", Operator),
    ("ForgetObject", Operator),
    ("ClearScene", Operator),
    // Changing what the line does.
    ("CreateTemplate", Engineer),
    ("DeleteTemplate", Engineer),
    ("PutTask", Engineer),
    ("ActivateTask", Engineer),
    ("PutGoldenImage", Engineer),
    ("DeleteGoldenImage", Engineer),
    ("ReplayInspection", Engineer),
    ("CreateContainer", Engineer),
    ("DeleteContainer", Engineer),
    ("Calibrate", Engineer),
    ("CalibrateHandEye", Engineer),
    ("CalibratePanTilt", Engineer),
    ("TeachObjectClass", Engineer),
    ("ForgetObjectExample", Engineer),
    ("SetIllumination", Engineer),
    ("SetFeature", Engineer),
    ("ListAuditRecords", Engineer),
    ("VerifyAudit", Engineer),
    // What cannot be undone: a task's versions and every result kept for it, the archive.
    ("DeleteTask", Admin),
    ("DeleteArchivedResults", Admin),
];

/// The least role `operation` needs; `None` for a name not in the table.
pub fn required(operation: &str) -> Option<Role> {
    TABLE
        .iter()
        .find(|(name, _)| *name == operation)
        .map(|(_, role)| *role)
}

/// The table's name of a gRPC path: its method's (`/rovis.v1.InspectionService/Inspect` is
/// `Inspect`).
pub fn grpc_operation(path: &str) -> &str {
    path.rsplit('/').next().unwrap_or(path)
}
