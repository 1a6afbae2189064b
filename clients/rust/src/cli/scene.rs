//! `rovis scene`: the World Model's objects in the robot's base frame, watched as they change,
//! forgotten when the robot has taken them.

use clap::Subcommand;
use futures::StreamExt;
use rovis_client::RovisClient;
use rovis_client::proto as pb;

use super::print::show;

#[derive(Debug, Subcommand)]
pub enum SceneCommand {
    /// The objects Reconstruct has found, each once however many views saw it: id, class,
    /// position in the base frame (mm) with its 1σ, views, and whether it is stale (not found
    /// the last time it should have been seen).
    Show,
    /// The scene, then one line per change until interrupted.
    Watch,
    /// Remove one object (by its id, `bottle-3`).
    Forget { id: String },
    /// Remove every object.
    Clear,
}

pub async fn scene(client: &RovisClient, command: SceneCommand, json: bool) -> anyhow::Result<()> {
    match command {
        SceneCommand::Show => show(json, &client.get_scene().await?, print_scene),
        SceneCommand::Watch => {
            let mut changes = client.watch_scene().await?;
            while let Some(change) = changes.next().await {
                let change = change?;
                if json {
                    println!("{}", serde_json::to_string(&change)?);
                } else {
                    print_change(&change);
                }
            }
            Ok(())
        }
        SceneCommand::Forget { id } => show(json, &client.forget_object(id).await?, |answer| {
            if let Some(object) = &answer.forgotten {
                println!("forgot {} ({})", object.id, object.class_name);
            }
        }),
        SceneCommand::Clear => show(json, &client.clear_scene().await?, |answer| {
            println!("removed {} object(s)", answer.removed);
        }),
    }
}

fn print_scene(scene: &pb::GetSceneResponse) {
    if scene.objects.is_empty() {
        println!("the scene is empty (revision {})", scene.revision);
        return;
    }
    println!(
        "{:<12} {:<7} {:>28} {:>20} {:>5}  shape",
        "id", "class", "position in base (mm)", "±1σ (mm)", "views"
    );
    for object in &scene.objects {
        print_object(object);
    }
    println!("revision {}, frame '{}'", scene.revision, scene.frame_id);
}

fn print_object(object: &pb::SceneObject) {
    let p = object.position_m.unwrap_or_default();
    let sigma = |axis: usize| {
        object
            .covariance
            .get(axis * 4)
            .map_or(0.0, |variance| variance.max(0.0).sqrt() * 1e3)
    };
    let shape = object
        .primitive
        .as_ref()
        .map_or(String::new(), |primitive| {
            let mm: Vec<String> = primitive
                .dimensions
                .iter()
                .map(|value| format!("{:.0}", value * 1e3))
                .collect();
            match primitive.kind() {
                pb::collision_primitive::Kind::Cylinder => {
                    format!("cylinder h×r {} mm", mm.join("×"))
                }
                _ => format!("box {} mm", mm.join("×")),
            }
        });
    println!(
        "{:<12} {:<7} {:>28} {:>20} {:>5}  {}{}",
        object.id,
        object.class_name,
        format!("{:.1} {:.1} {:.1}", p.x * 1e3, p.y * 1e3, p.z * 1e3),
        format!("{:.1} {:.1} {:.1}", sigma(0), sigma(1), sigma(2)),
        object.observations,
        shape,
        if object.stale { "  STALE" } else { "" }
    );
}

fn print_change(change: &pb::SceneChange) {
    match &change.change {
        Some(pb::scene_change::Change::Snapshot(scene)) => print_scene(scene),
        Some(pb::scene_change::Change::Added(object)) => {
            print!("added   ");
            print_object(object);
        }
        Some(pb::scene_change::Change::Updated(object)) => {
            print!("updated ");
            print_object(object);
        }
        Some(pb::scene_change::Change::Removed(removed)) => {
            println!("removed {}: {}", removed.id, removed.reason);
        }
        None => {}
    }
}
