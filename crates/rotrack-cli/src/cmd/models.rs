//! `rotrack models`: list the known models and fetch them into the local model folder.

use std::path::PathBuf;

use rotrack::infer::models::{self, Fetched};

/// Arguments of `rotrack models`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    action: Action,
}

#[derive(clap::Subcommand)]
enum Action {
    /// List the catalogue: name, size, sha256, and where each model is found (if anywhere).
    List,
    /// Make models available: a verified copy in ROTRACK_MODEL_CACHE or the model folder, else a
    /// download from the upstream source, checked against its sha256. A derived model
    /// (`mobilesam/encoder_int8.onnx`) is made here from its source model, then checked the same way.
    Fetch {
        /// Model names (e.g. `yolox_nano.onnx`); every catalogue model when none is given.
        names: Vec<String>,
        /// Download into this folder instead of the user model folder (ROTRACK_MODEL_DIR or
        /// ~/.cache/rotrack/models).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Also accept a file with this sha256 (after checking it yourself), e.g. an upstream export
        /// whose hash the catalogue does not record.
        #[arg(long = "accept-sha256")]
        accept: Vec<String>,
    },
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.action {
        Action::List => list(),
        Action::Fetch { names, dir, accept } => fetch(names, dir, accept),
    }
}

fn list() -> anyhow::Result<()> {
    outln!(
        "search order: {}",
        models::search_dirs()
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    )?;
    for e in models::catalogue() {
        let status = match models::resolve(&e.name, None, None) {
            Ok(p) => format!("found {}", p.display()),
            Err(err @ rotrack::infer::InferError::Checksum { .. }) => format!("BAD {err}"),
            Err(_) => "not found (run `rotrack models fetch`)".into(),
        };
        outln!(
            "{}\n  {} ({} bytes)\n  sha256 {}\n  from {}\n  {status}",
            e.name,
            e.summary,
            e.size,
            e.sha256.join(" | "),
            e.upstream
                .iter()
                .map(|u| u.describe())
                .collect::<Vec<_>>()
                .join(", ")
        )?;
    }
    Ok(())
}

/// The catalogue entries a name asks for: its exact name, the name without `.onnx`
/// (`yolox_nano`), or a folder of models (`mobilesam`: encoder and decoder).
fn select(name: &str) -> Vec<models::ModelEntry> {
    let folder = format!("{}/", name.trim_end_matches('/'));
    models::catalogue()
        .into_iter()
        .filter(|e| {
            e.name == name
                || e.name.strip_suffix(".onnx") == Some(name)
                || e.name.starts_with(&folder)
        })
        .collect()
}

fn fetch(names: Vec<String>, dir: Option<PathBuf>, accept: Vec<String>) -> anyhow::Result<()> {
    let dest = dir.unwrap_or_else(models::user_model_dir);
    let entries = if names.is_empty() {
        models::catalogue()
    } else {
        let mut picked = Vec::new();
        for n in &names {
            let matching = select(n);
            if matching.is_empty() {
                let known = models::catalogue()
                    .into_iter()
                    .map(|e| e.name)
                    .collect::<Vec<_>>()
                    .join(", ");
                anyhow::bail!("unknown model `{n}`; known: {known} (or `yolox_nano`, `mobilesam`, `mobilesam/encoder_int8`)");
            }
            picked.extend(matching);
        }
        picked
    };
    let mut failed = 0;
    for e in entries {
        match models::fetch_with(&e, &dest, &accept, rotrack::MODEL_DERIVER) {
            Ok(Fetched::Cached(p)) => outln!("{}: verified {}", e.name, p.display())?,
            Ok(Fetched::Downloaded { path, from }) => {
                outln!("{}: downloaded from {from} to {}", e.name, path.display())?
            }
            Ok(Fetched::Made { path, from }) => {
                outln!("{}: {from}, written to {}", e.name, path.display())?
            }
            Err(err) => {
                errln!("{}: {err}", e.name);
                failed += 1;
            }
        }
    }
    anyhow::ensure!(failed == 0, "{failed} model(s) could not be fetched");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::select;

    fn names(n: &str) -> Vec<String> {
        select(n).into_iter().map(|e| e.name).collect()
    }

    #[test]
    fn short_names_select_catalogue_entries() {
        assert_eq!(names("yolox_nano"), ["yolox_nano.onnx"]);
        assert_eq!(names("yolox_nano.onnx"), ["yolox_nano.onnx"]);
        assert_eq!(
            names("mobilesam"),
            [
                "mobilesam/encoder.onnx",
                "mobilesam/decoder.onnx",
                "mobilesam/encoder_int8.onnx"
            ]
        );
        assert_eq!(
            names("mobilesam/encoder_int8"),
            ["mobilesam/encoder_int8.onnx"]
        );
        assert_eq!(names("mobilesam/decoder.onnx"), ["mobilesam/decoder.onnx"]);
        assert!(names("yolo").is_empty());
        assert!(names("mobile").is_empty());
    }
}
