//! OPC UA for the line's PLC and MES (`[opcua]`, off by default): rovisd's vision system in the
//! shape of OPC 40100 (`nodes`), the methods a PLC calls over the same domain calls as gRPC
//! (`methods`), and every inspection result in ResultManagement with a ResultReady event
//! (`results`). Built on async-opcua; its sessions, subscriptions and security are its own.

mod methods;
mod nodes;
mod result_queries;
mod results;

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use opcua::crypto::SecurityPolicy;
use opcua::server::address_space::AddressSpace;
use opcua::server::diagnostics::NamespaceMetadata;
use opcua::server::node_manager::memory::{
    InMemoryNodeManager, InMemoryNodeManagerBuilder, InMemoryNodeManagerImpl,
};
use opcua::server::node_manager::{MethodCall, RequestContext, ServerContext};
use opcua::server::{ANONYMOUS_USER_TOKEN_ID, ServerBuilder, ServerEndpoint, ServerUserToken};
use opcua::sync::RwLock;
use opcua::types::{
    DataValue, Identifier, LocalizedText, MessageSecurityMode, StatusCode, Variant,
    VariantScalarTypeId,
};
use tokio::net::TcpListener;

pub use nodes::NAMESPACE;

use crate::config::{OpcuaConfig, OpcuaSecurity};
use crate::inspection::FeedEvent;
use crate::model::camera::CameraState;
use crate::state::AppState;

/// The role table's names of every method served, for the test that the table covers them.
#[cfg(test)]
pub(crate) fn method_names() -> Vec<&'static str> {
    let mut names = methods::names();
    names.push("ActivateTask");
    names
}

/// How often the state machine and the recipe list are brought up to date.
const REFRESH: Duration = Duration::from_secs(1);
/// Most sessions at once: a cell has a PLC, an MES, an engineer's UaExpert.
const MAX_SESSIONS: usize = 20;

type Nodes = InMemoryNodeManager<RovisNodes>;

/// Our namespace's node manager: the address space is async-opcua's in-memory one; method
/// calls come here.
struct RovisNodes {
    namespace: u16,
    state: Arc<AppState>,
    recipes: Arc<methods::Recipes>,
}

#[async_trait::async_trait]
impl InMemoryNodeManagerImpl for RovisNodes {
    async fn init(&self, address_space: &mut AddressSpace, _context: ServerContext) {
        nodes::build(address_space, self.namespace);
    }

    fn name(&self) -> &str {
        "rovis"
    }

    fn namespaces(&self) -> Vec<NamespaceMetadata> {
        vec![NamespaceMetadata {
            namespace_uri: NAMESPACE.to_owned(),
            namespace_index: self.namespace,
            is_namespace_subset: Some(false),
            ..Default::default()
        }]
    }

    async fn call(
        &self,
        context: &RequestContext,
        _address_space: &RwLock<AddressSpace>,
        methods_to_call: &mut [&mut &mut MethodCall],
    ) -> Result<(), StatusCode> {
        for method in methods_to_call {
            let Identifier::String(id) = &method.method_id().identifier else {
                method.set_status(StatusCode::BadMethodInvalid);
                continue;
            };
            let id = id.as_ref().to_owned();
            let started = std::time::Instant::now();
            // The same role table and admission as a gRPC request's: refused when the user's
            // role may not call it, shed at once when the server is full.
            let caller = self.state.gate.opcua_caller(&context.token.0);
            let admitted = self
                .state
                .gate
                .permit(&caller, methods::operation(&id, method.arguments()))
                .and_then(|()| self.state.gate.admit("opcua", &id, None, None, None));
            let outcome = match admitted {
                Ok(admission) => {
                    // Bounded like a gRPC or HTTP request: a PLC's call that hangs on a camera
                    // must not hold its admission, nor the session, for ever.
                    let timeout =
                        Duration::from_millis(self.state.config.server.request_timeout_ms);
                    let call = admission.context.scope(caller.scope(methods::call(
                        &self.state,
                        &self.recipes,
                        &id,
                        method.arguments(),
                    )));
                    match tokio::time::timeout(timeout, call).await {
                        Ok(outcome) => outcome,
                        Err(_) => Err(crate::error::ServiceError::DeadlineExceeded(format!(
                            "the method took longer than {} ms",
                            timeout.as_millis()
                        ))
                        .into()),
                    }
                }
                Err(error) => Err(error.into()),
            };
            let status = outcome
                .as_ref()
                .map_or_else(|refusal| refusal.status, |_| StatusCode::Good);
            self.state.metrics.observe_opcua(
                methods::label(&id),
                &status.to_string(),
                started.elapsed().as_secs_f64(),
            );
            match outcome {
                Ok(outputs) => {
                    method.set_outputs(outputs);
                    method.set_status(StatusCode::Good);
                }
                Err(refusal) => {
                    tracing::info!(method = %id, status = %refusal.status, reason = %refusal.message, "OPC UA call refused");
                    if let Some((index, status)) = refusal.argument {
                        let mut statuses = vec![StatusCode::Good; method.arguments().len()];
                        if let Some(slot) = statuses.get_mut(index) {
                            *slot = status;
                        }
                        method.set_argument_error(statuses);
                    }
                    method.set_status(refusal.status);
                }
            }
        }
        Ok(())
    }
}

fn endpoint(security: OpcuaSecurity, user_tokens: &[String]) -> ServerEndpoint {
    let (policy, mode) = match security {
        OpcuaSecurity::None => (SecurityPolicy::None, MessageSecurityMode::None),
        OpcuaSecurity::Basic256sha256Sign => {
            (SecurityPolicy::Basic256Sha256, MessageSecurityMode::Sign)
        }
        OpcuaSecurity::Basic256sha256SignEncrypt => (
            SecurityPolicy::Basic256Sha256,
            MessageSecurityMode::SignAndEncrypt,
        ),
        OpcuaSecurity::Aes256sha256rsapssSignEncrypt => (
            SecurityPolicy::Aes256Sha256RsaPss,
            MessageSecurityMode::SignAndEncrypt,
        ),
    };
    // On the unsecured endpoint a password would travel in the clear (async-opcua offers no
    // separate password encryption there), so it takes anonymous clients only.
    let tokens: Vec<String> = if policy == SecurityPolicy::None {
        user_tokens
            .iter()
            .filter(|token| *token == ANONYMOUS_USER_TOKEN_ID)
            .cloned()
            .collect()
    } else {
        user_tokens.to_vec()
    };
    ServerEndpoint::new("/", policy, mode, &tokens)
}

/// The server as configured, on `port` (the bound listener's).
fn builder(
    config: &OpcuaConfig,
    data_dir: &std::path::Path,
    port: u16,
) -> anyhow::Result<ServerBuilder> {
    let host = config.endpoint_host();
    let mut builder = ServerBuilder::new()
        .application_name("rovisd")
        .application_uri(config.application_uri.clone())
        .product_uri("urn:rovis")
        .create_sample_keypair(true)
        .pki_dir(config.pki_dir(data_dir))
        .certificate_path("own/cert.der")
        .private_key_path("private/private.pem")
        .trust_client_certs(config.trust_client_certs)
        .host(host.clone())
        .port(port)
        .discovery_urls(vec![format!("opc.tcp://{host}:{port}/")])
        .max_sessions(MAX_SESSIONS)
        .diagnostics_enabled(false);
    let mut tokens = Vec::new();
    for (index, user) in config.users.iter().enumerate() {
        let id = crate::runtime::gate::opcua_user_token_id(index);
        builder = builder.add_user_token(
            id.clone(),
            ServerUserToken::user_pass(user.name.clone(), user.password(index)?),
        );
        tokens.push(id);
    }
    if config.allow_anonymous {
        tokens.push(ANONYMOUS_USER_TOKEN_ID.to_owned());
    }
    for security in &config.security {
        builder = builder.add_endpoint(security.name(), endpoint(*security, &tokens));
    }
    Ok(builder)
}

/// Serves OPC UA on `listener` until `stopped` completes.
pub async fn serve(
    state: Arc<AppState>,
    listener: TcpListener,
    stopped: impl Future<Output = ()> + Send,
) -> anyhow::Result<()> {
    let port = listener.local_addr()?.port();
    let config = &state.config.opcua;
    let recipes = Arc::new(methods::Recipes::default());
    let node_state = state.clone();
    let node_recipes = recipes.clone();
    let (server, handle) = builder(config, &state.config.storage.data_dir, port)?
        .with_node_manager(InMemoryNodeManagerBuilder::new(
            move |context: ServerContext, address_space: &mut AddressSpace| {
                let namespace = opcua::server::address_space::add_namespaces(
                    &context,
                    address_space,
                    &[NAMESPACE],
                )[0];
                RovisNodes {
                    namespace,
                    state: node_state,
                    recipes: node_recipes,
                }
            },
        ))
        .build()
        .map_err(|error| anyhow::anyhow!("the OPC UA server's configuration: {error}"))?;
    let nodes = handle
        .node_managers()
        .get_of_type::<Nodes>()
        .context("the OPC UA node manager")?;
    let namespace = nodes.inner().namespace;
    let subscriptions = handle.subscriptions().clone();
    let publish_nodes = nodes.clone();
    let publish_subscriptions = subscriptions.clone();
    let mut feed = state.inspection.results.subscribe();
    let publisher = tokio::spawn(async move {
        loop {
            match feed.recv().await {
                Ok(FeedEvent::Result(result)) => {
                    publish(&publish_nodes, &publish_subscriptions, namespace, &result);
                }
                Ok(FeedEvent::TaskDeleted(task)) => {
                    let mut address_space = publish_nodes.address_space().write();
                    results::remove_task_object(&mut address_space, namespace, &task);
                }
                Err(tokio::sync::broadcast::error::RecvError::Lagged(missed)) => {
                    tracing::warn!(
                        missed,
                        "OPC UA fell behind the inspection results; the newest are published"
                    );
                }
                Err(tokio::sync::broadcast::error::RecvError::Closed) => return,
            }
        }
    });
    let refresh_state = state.clone();
    let refresh_nodes = nodes.clone();
    let refresher = tokio::spawn(async move {
        let mut ticks = tokio::time::interval(REFRESH);
        loop {
            ticks.tick().await;
            refresh(
                &refresh_state,
                &recipes,
                &refresh_nodes,
                &subscriptions,
                namespace,
            )
            .await;
        }
    });
    tracing::info!(port, endpoints = ?config.security.iter().map(|s| s.name()).collect::<Vec<_>>(), "OPC UA listening");
    let token = handle.token().clone();
    let run = server.run_with(listener);
    tokio::pin!(run);
    let outcome = tokio::select! {
        outcome = &mut run => outcome,
        () = stopped => {
            token.cancel();
            run.await
        }
    };
    publisher.abort();
    refresher.abort();
    outcome.map_err(|error| anyhow::anyhow!("serving OPC UA: {error}"))
}

/// A result into LastResult and its task's object, and the ResultReady event.
fn publish(
    nodes: &Nodes,
    subscriptions: &opcua::server::SubscriptionCache,
    namespace: u16,
    result: &rovis_proto::rovis::v1::InspectResponse,
) {
    let values = results::values(result, opcua::types::DateTime::now());
    let writes = {
        let mut address_space = nodes.address_space().write();
        if !address_space.node_exists(&nodes::node(namespace, nodes::RESULTS)) {
            // The server has not built its address space yet; nobody can be listening.
            return;
        }
        results::writes(&mut address_space, namespace, result, &values)
    };
    if let Err(status) = nodes.set_values(
        subscriptions,
        writes.iter().map(|(id, value)| (id, None, value.clone())),
    ) {
        tracing::error!(%status, task = %result.task, "cannot publish the result over OPC UA");
    }
    let event = results::ResultReady::new(namespace, result, values);
    let emitters = results::ResultReady::emitters(namespace);
    subscriptions.notify_events(
        emitters
            .iter()
            .map(|emitter| (&event as &dyn opcua::nodes::Event, emitter)),
    );
}

/// The state machine from the cameras, and the recipe list from the store.
async fn refresh(
    state: &AppState,
    recipes: &methods::Recipes,
    nodes: &Nodes,
    subscriptions: &opcua::server::SubscriptionCache,
    namespace: u16,
) {
    if !nodes
        .address_space()
        .read()
        .node_exists(&nodes::node(namespace, nodes::VISION_SYSTEM))
    {
        // The server has not built its address space yet.
        return;
    }
    let (vision_state, reason) = vision_state(state);
    let mut values = vec![
        (
            nodes::CURRENT_STATE,
            Variant::from(LocalizedText::new("en", vision_state.name())),
        ),
        (nodes::STATE_REASON, Variant::from(reason)),
    ];
    let (active, version) = recipes.active();
    values.push((nodes::ACTIVE_RECIPE, Variant::from(active)));
    values.push((nodes::ACTIVE_RECIPE_VERSION, Variant::from(version)));
    match crate::inspection::list_tasks(state).await {
        Ok(list) => {
            let names = list
                .tasks
                .iter()
                .map(|task| Variant::from(task.name.as_str()));
            let versions = list.tasks.iter().map(|task| Variant::from(task.version));
            values.push((
                nodes::RECIPES,
                Variant::from((VariantScalarTypeId::String, names.collect::<Vec<_>>())),
            ));
            values.push((
                nodes::RECIPE_VERSIONS,
                Variant::from((VariantScalarTypeId::UInt32, versions.collect::<Vec<_>>())),
            ));
        }
        Err(error) => tracing::warn!(%error, "OPC UA: cannot list the recipes"),
    }
    let ids: Vec<_> = values
        .iter()
        .map(|(id, _)| nodes::node(namespace, id))
        .collect();
    // Only changes are written, so subscribers hear of changes, not of every refresh.
    let changed: Vec<_> = {
        let address_space = nodes.address_space().read();
        ids.iter()
            .zip(values)
            .filter(|(id, (_, value))| current_value(&address_space, id).as_ref() != Some(value))
            .map(|(id, (_, value))| (id, None, DataValue::new_now(value)))
            .collect()
    };
    if !changed.is_empty()
        && let Err(status) = nodes.set_values(subscriptions, changed.into_iter())
    {
        tracing::error!(%status, "cannot update the OPC UA vision system state");
    }
}

fn current_value(address_space: &AddressSpace, id: &opcua::types::NodeId) -> Option<Variant> {
    match address_space.find(id)? {
        opcua::nodes::NodeType::Variable(variable) => {
            variable
                .value(
                    opcua::types::TimestampsToReturn::Neither,
                    &opcua::types::NumericRange::None,
                    &opcua::types::DataEncoding::Binary,
                    0.0,
                )
                .value
        }
        _ => None,
    }
}

/// OPC 40100's state from the cameras': Halted while shutting down, Error while a camera is
/// lost, Preoperational until each has delivered a frame, else Operational; and why.
fn vision_state(state: &AppState) -> (nodes::VisionState, String) {
    if *state.shutting_down.borrow() {
        return (nodes::VisionState::Halted, "rovisd is shutting down".into());
    }
    let lost: Vec<String> = state
        .cameras
        .all()
        .filter(|camera| camera.health().state == CameraState::Reconnecting)
        .map(|camera| format!("camera '{}' is reconnecting", camera.id()))
        .collect();
    if !lost.is_empty() {
        return (nodes::VisionState::Error, lost.join("; "));
    }
    if !state.cameras.all_delivered() {
        return (
            nodes::VisionState::Preoperational,
            "waiting for every camera's first frame".into(),
        );
    }
    (nodes::VisionState::Operational, String::new())
}
