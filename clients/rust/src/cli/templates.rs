//! `rovis template ...`: the paper's template selection, rectangles of frames kept as inspection
//! templates.

use std::path::PathBuf;

use clap::Subcommand;
use rovis_client::{RovisClient, proto as pb};

use super::files::save_image;
use super::parse::{SourceArguments, frame_source, parse_rect};
use super::print::show;

#[derive(Debug, Subcommand)]
pub enum TemplateCommand {
    /// Template selection: store a rectangle of a camera's frame or an image file as a
    /// template; the rectangle is also where inspections expect it.
    Create {
        name: String,
        #[command(flatten)]
        source: SourceArguments,
        #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect)]
        roi: pb::Rect,
        #[arg(long, default_value = "")]
        description: String,
    },
    List,
    /// Show a template; -o writes its image.
    Show {
        name: String,
        #[arg(short, long, value_name = "FILE.png")]
        output: Option<PathBuf>,
    },
    /// Delete a template no task uses.
    Delete {
        name: String,
    },
}

pub async fn template(
    client: &RovisClient,
    command: TemplateCommand,
    json: bool,
) -> anyhow::Result<()> {
    match command {
        TemplateCommand::Create {
            name,
            source,
            roi,
            description,
        } => {
            let request = pb::CreateTemplateRequest {
                name,
                description,
                source: Some(frame_source(source)?),
                rect: Some(roi),
            };
            let response = client.create_template(request).await?;
            show(json, &response, |response| {
                print_templates(response.template.as_slice())
            })?;
        }
        TemplateCommand::List => {
            let response = client.list_templates().await?;
            show(json, &response, |response| {
                print_templates(&response.templates)
            })?;
        }
        TemplateCommand::Show { name, output } => {
            let mut response = client.get_template(&name).await?;
            save_image(response.image.as_mut(), output.as_deref())?;
            show(json, &response, |response| {
                print_templates(response.template.as_slice());
                if let Some(path) = &output {
                    println!("wrote {}", path.display());
                }
            })?;
        }
        TemplateCommand::Delete { name } => {
            let response = client.delete_template(&name).await?;
            show(json, &response, |_| println!("deleted template '{name}'"))?;
        }
    }
    Ok(())
}

fn print_templates(templates: &[pb::InspectionTemplate]) {
    println!(
        "{:<16} {:>22} {:>11}  {:<12} DESCRIPTION",
        "NAME", "RECT (x,y w×h)", "SOURCE", "SHA-256"
    );
    for template in templates {
        let rect = template.rect.unwrap_or_default();
        println!(
            "{:<16} {:>22} {:>11}  {:<12} {}",
            template.name,
            format!("{},{} {}x{}", rect.x, rect.y, rect.width, rect.height),
            format!("{}x{}", template.source_width, template.source_height),
            template.sha256.get(..12).unwrap_or(""),
            template.description
        );
    }
}
