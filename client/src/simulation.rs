//! SimulationService: a synthetic camera's light and ground truth.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::simulation_service_client::SimulationServiceClient;
use tonic::transport::Channel;

use crate::{ClientError, RovisClient};

impl RovisClient {
    fn simulation(&self) -> SimulationServiceClient<Channel> {
        SimulationServiceClient::new(self.channel.clone())
    }

    pub async fn set_illumination(
        &self,
        camera_id: &str,
        illuminance_lux: f64,
        color_temperature_k: f64,
    ) -> Result<pb::SetIlluminationResponse, ClientError> {
        let request = pb::SetIlluminationRequest {
            camera_id: camera_id.into(),
            illumination: Some(pb::Illumination {
                illuminance_lux,
                color_temperature_k,
            }),
        };
        Ok(self
            .simulation()
            .set_illumination(self.request(request))
            .await?
            .into_inner())
    }

    pub async fn ground_truth(
        &self,
        camera_id: &str,
    ) -> Result<pb::GetGroundTruthResponse, ClientError> {
        Ok(self
            .simulation()
            .get_ground_truth(self.request(pb::GetGroundTruthRequest {
                camera_id: camera_id.into(),
            }))
            .await?
            .into_inner())
    }
}
