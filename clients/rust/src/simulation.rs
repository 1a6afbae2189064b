//! SimulationService: a synthetic camera's light and ground truth.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::simulation_service_client::SimulationServiceClient;

rpcs! {
    simulation: SimulationServiceClient;

    unary set_illumination(camera_id: &str, illuminance_lux: f64, color_temperature_k: f64)
        -> pb::SetIlluminationResponse
        = pb::SetIlluminationRequest {
            camera_id: camera_id.into(),
            illumination: Some(pb::Illumination {
                illuminance_lux,
                color_temperature_k,
            }),
        };
    unary get_ground_truth(camera_id: &str) -> pb::GetGroundTruthResponse
        = pb::GetGroundTruthRequest { camera_id: camera_id.into() };
}
