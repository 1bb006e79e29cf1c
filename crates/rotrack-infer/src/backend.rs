//! The `InferenceBackend` role, its loaders in the component registry, and backend selection with
//! an ordered fallback list.

use std::path::Path;

use rotrack_core::registry::{BuildContext, Role};

use crate::error::{InferError, Result};
use crate::tensor::{Tensor, TensorInfo};

/// A loaded model that runs on f32 tensors.
pub trait InferenceBackend: Send {
    /// The backend kind (`tract`, `ort`).
    fn kind(&self) -> &'static str;

    /// The model's inputs, in graph order.
    fn inputs(&self) -> &[TensorInfo];

    /// The model's outputs, in graph order.
    fn outputs(&self) -> &[TensorInfo];

    /// Runs the model on named inputs (every model input exactly once) and returns every output,
    /// in graph order, by name. Inputs are borrowed so a caller can reuse a large tensor (an image
    /// embedding) across runs.
    fn run(&mut self, inputs: &[(&str, &Tensor)]) -> Result<Vec<(String, Tensor)>>;

    /// A hint that [`run`](Self::run) follows shortly (a detector calls it before it prepares a
    /// frame's input): a backend whose worker threads sleep between runs may wake them now, so
    /// that the wake-up overlaps the caller's work. The default does nothing.
    fn prepare(&mut self) {}

    /// Where the model runs, when the backend can run it elsewhere than the CPU (an execution
    /// provider: `CUDAExecutionProvider`, or `CPU` after a fallback); `None` for CPU-only backends.
    fn device(&self) -> Option<String> {
        None
    }
}

/// What the registry builds for a `[... .backend]` table: a configured backend that loads models.
///
/// A backend needs the model file as well as its config, so the registry builds a loader from the
/// config, and the component that owns the model (a detector, a segmenter) calls [`load`](Self::load).
pub trait BackendLoader: Send {
    /// The backend kind.
    fn kind(&self) -> &'static str;

    /// Loads and prepares `model` (an ONNX file). A missing runtime library, a truncated or invalid
    /// file are errors, never panics.
    fn load(&self, model: &Path) -> Result<Box<dyn InferenceBackend>>;
}

impl Role for dyn BackendLoader {
    const NAME: &'static str = "backend";
}

/// The backend used when a component has no `backend` table.
pub const DEFAULT_BACKEND: &str = "tract";

/// What backend kind `auto` tries, in order: ONNX Runtime when its library loads (the fastest
/// everywhere it was measured), else rotrack's own `native` engine (faster than tract with AVX-512
/// and with its portable kernels; it refuses models with operators it does not run), else tract.
pub const AUTO_ORDER: [&str; 3] = ["ort", "native", "tract"];

/// Which backend a component ended up with, and why (for `rotrack run`'s summary).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BackendChoice {
    /// The table's TOML path (`detector.backend`).
    pub at: String,
    /// The model file.
    pub model: String,
    /// The kind that loaded it.
    pub kind: String,
    /// Why that kind: the configured one, or what failed before it.
    pub why: String,
}

static CHOICES: std::sync::Mutex<Vec<BackendChoice>> = std::sync::Mutex::new(Vec::new());

/// The backend choices made so far in this process (every [`load_backend`] that succeeded), and
/// forgets them.
pub fn take_choices() -> Vec<BackendChoice> {
    std::mem::take(&mut *CHOICES.lock().unwrap_or_else(|e| e.into_inner()))
}

fn record(choice: BackendChoice) {
    tracing::info!(
        "{}: backend `{}` for {} ({})",
        choice.at,
        choice.kind,
        choice.model,
        choice.why
    );
    CHOICES
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(choice);
}

/// Loads `model` with the backend described by `table` (the `[detector.backend]` table; `None` means
/// `kind = "tract"`), trying the kinds listed in its `fallback` key in order when the first cannot be
/// built or cannot load the model.
///
/// `fallback` is an array of kind names or of tables with their own `kind` and options:
/// ```toml
/// [detector.backend]
/// kind = "ort"
/// threads = 2
/// fallback = ["tract"]          # or [{ kind = "tract", threads = 2 }]
/// ```
/// A config error (a misspelt key) is reported at once; an unknown kind (a backend compiled out) or a
/// load failure moves on to the next entry with a warning. When every entry fails, the error lists
/// each failure. `at` is the table's TOML path, for messages.
///
/// `kind = "auto"` (with at most a `threads` key) tries [`AUTO_ORDER`]: `ort`, `native`, `tract`.
/// The choice and its reason are logged and kept for [`take_choices`].
pub fn load_backend(
    table: Option<&toml::Table>,
    at: &str,
    ctx: &BuildContext,
    model: &Path,
) -> rotrack_core::Result<Box<dyn InferenceBackend>> {
    let auto = primary_kind(table) == "auto";
    let candidates = if auto {
        auto_candidates(table, at, ctx)?
    } else {
        candidates(table, at, ctx)?
    };
    let mut failures = Vec::new();
    for (i, candidate) in candidates.iter().enumerate() {
        let kind = candidate
            .get("kind")
            .and_then(|k| k.as_str())
            .unwrap_or("?")
            .to_string();
        let attempt = match ctx.build::<dyn BackendLoader>(candidate, at) {
            Ok(loader) => loader.load(model).map_err(|e| e.to_string()),
            Err(e @ rotrack_core::Error::Config { .. }) => return Err(e),
            Err(e) => Err(e.to_string()),
        };
        match attempt {
            Ok(backend) => {
                let why = match (auto, i) {
                    (true, 0) => "auto: its library loaded".to_string(),
                    (true, _) => format!("auto, after {}", failures.join("; ")),
                    (false, 0) => "as configured".to_string(),
                    (false, _) => {
                        tracing::warn!(
                            "{at}: using fallback backend `{kind}` after: {}",
                            failures.join("; ")
                        );
                        format!("fallback, after {}", failures.join("; "))
                    }
                };
                let why = match backend.device() {
                    Some(d) => format!("{why}; on {d}"),
                    None => why,
                };
                record(BackendChoice {
                    at: at.to_string(),
                    model: model.display().to_string(),
                    kind: kind.clone(),
                    why,
                });
                return Ok(backend);
            }
            Err(message) => failures.push(format!("`{kind}`: {message}")),
        }
    }
    Err(rotrack_core::Error::component(
        format!("{at} in {}", ctx.source),
        format!(
            "no backend could load {}: {}",
            model.display(),
            failures.join("; ")
        ),
    ))
}

/// The candidates of `kind = "auto"`: each registered kind of [`AUTO_ORDER`], with `threads`.
fn auto_candidates(
    table: Option<&toml::Table>,
    at: &str,
    ctx: &BuildContext,
) -> rotrack_core::Result<Vec<toml::Table>> {
    let mut options = table.cloned().unwrap_or_default();
    options.remove("kind");
    let threads = options.remove("threads");
    if let Some(k) = options.keys().next() {
        return Err(rotrack_core::Error::Config {
            role: at.to_string(),
            kind: "auto".into(),
            source_name: ctx.source.clone(),
            message: format!(
                "`auto` takes only `threads` (it picks among {}); found `{k}`: name a kind to set its options",
                AUTO_ORDER.join(", ")
            ),
        });
    }
    let registered = rotrack_core::registry::kinds(<dyn BackendLoader as Role>::NAME);
    Ok(AUTO_ORDER
        .iter()
        .filter(|k| registered.contains(k))
        .map(|k| {
            let mut t = toml::Table::new();
            t.insert("kind".into(), toml::Value::String(k.to_string()));
            if let Some(n) = &threads {
                t.insert("threads".into(), n.clone());
            }
            t
        })
        .collect())
}

/// The primary table (without `fallback`) followed by each fallback as a table.
fn candidates(
    table: Option<&toml::Table>,
    at: &str,
    ctx: &BuildContext,
) -> rotrack_core::Result<Vec<toml::Table>> {
    let mut primary = table.cloned().unwrap_or_default();
    if !primary.contains_key("kind") {
        primary.insert("kind".into(), toml::Value::String(DEFAULT_BACKEND.into()));
    }
    let config_error = |message: String| rotrack_core::Error::Config {
        role: at.to_string(),
        kind: primary_kind(table),
        source_name: ctx.source.clone(),
        message,
    };
    let fallback = primary.remove("fallback");
    let mut out = vec![primary];
    match fallback {
        None => {}
        Some(toml::Value::Array(items)) => {
            for item in items {
                match item {
                    toml::Value::String(kind) => {
                        let mut t = toml::Table::new();
                        t.insert("kind".into(), toml::Value::String(kind));
                        out.push(t);
                    }
                    toml::Value::Table(t) if t.contains_key("kind") && !t.contains_key("fallback") => out.push(t),
                    other => {
                        return Err(config_error(format!(
                            "`fallback` entries must be kind names or tables with a `kind` (and no nested \
                             `fallback`), found {other}"
                        )))
                    }
                }
            }
        }
        Some(other) => {
            return Err(config_error(format!(
                "`fallback` must be an array, found {other}"
            )))
        }
    }
    Ok(out)
}

fn primary_kind(table: Option<&toml::Table>) -> String {
    table
        .and_then(|t| t.get("kind"))
        .and_then(|k| k.as_str())
        .unwrap_or(DEFAULT_BACKEND)
        .to_string()
}

/// The number of threads a backend should use for a `threads` config value (0 = every core).
pub fn thread_count(threads: usize) -> usize {
    if threads > 0 {
        threads
    } else {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    }
}

/// The message of a caught panic (`std::panic::catch_unwind`'s payload), for backends that turn
/// an engine's panic into an error.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "panic".into())
}

/// The error a loader returns for a model path that is not a readable file.
pub fn check_model_file(backend: &str, model: &Path) -> Result<()> {
    match std::fs::metadata(model) {
        Ok(m) if m.is_file() => Ok(()),
        Ok(_) => Err(InferError::InvalidModel {
            backend: backend.into(),
            path: model.into(),
            message: "not a file".into(),
        }),
        Err(e) => Err(InferError::io(model, e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use serde::{Deserialize, Serialize};

    /// A backend that echoes its input, to test selection without a real runtime.
    struct Echo;
    impl InferenceBackend for Echo {
        fn kind(&self) -> &'static str {
            "test-echo"
        }
        fn inputs(&self) -> &[TensorInfo] {
            &[]
        }
        fn outputs(&self) -> &[TensorInfo] {
            &[]
        }
        fn run(&mut self, inputs: &[(&str, &Tensor)]) -> Result<Vec<(String, Tensor)>> {
            Ok(inputs
                .iter()
                .map(|(n, t)| (n.to_string(), (*t).clone()))
                .collect())
        }
    }

    #[derive(Default, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct EchoConfig {
        fail: bool,
    }

    struct EchoLoader(bool);
    impl BackendLoader for EchoLoader {
        fn kind(&self) -> &'static str {
            "test-echo"
        }
        fn load(&self, model: &Path) -> Result<Box<dyn InferenceBackend>> {
            if self.0 {
                return Err(InferError::Unavailable {
                    backend: "test-echo".into(),
                    message: "asked to fail".into(),
                });
            }
            check_model_file("test-echo", model)?;
            Ok(Box::new(Echo))
        }
    }

    fn build_echo(
        cfg: EchoConfig,
        _: &BuildContext,
    ) -> rotrack_core::Result<Box<dyn BackendLoader>> {
        Ok(Box::new(EchoLoader(cfg.fail)))
    }

    rotrack_core::register_component! {
        role: dyn BackendLoader,
        kind: "test-echo",
        summary: "test only: echoes its inputs",
        config: EchoConfig,
        build: build_echo,
    }

    fn table(s: &str) -> toml::Table {
        s.parse().unwrap()
    }

    #[test]
    fn falls_back_in_order_and_reports_every_failure() {
        let model = tempfile::NamedTempFile::new().unwrap();
        let ctx = BuildContext::new("t.toml");
        let t = table(
            "kind = \"nope\"\nfallback = [{ kind = \"test-echo\", fail = true }, \"test-echo\"]",
        );
        let mut b = load_backend(Some(&t), "detector.backend", &ctx, model.path()).unwrap();
        let x = Tensor::zeros(vec![2]);
        assert_eq!(b.run(&[("x", &x)]).unwrap()[0].1, x);

        let t = table("kind = \"nope\"\nfallback = [{ kind = \"test-echo\", fail = true }]");
        let e = load_backend(Some(&t), "detector.backend", &ctx, model.path())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("`nope`") && e.contains("asked to fail") && e.contains("t.toml"),
            "{e}"
        );
    }

    #[test]
    fn config_errors_are_not_swallowed_by_fallback() {
        let model = tempfile::NamedTempFile::new().unwrap();
        let ctx = BuildContext::new("t.toml");
        let t = table("kind = \"test-echo\"\nfial = true\nfallback = [\"test-echo\"]");
        let e = load_backend(Some(&t), "detector.backend", &ctx, model.path())
            .err()
            .unwrap();
        assert!(matches!(e, rotrack_core::Error::Config { .. }), "{e}");
        assert!(e.to_string().contains("fial"), "{e}");
        let t = table("kind = \"test-echo\"\nfallback = \"tract\"");
        let e = load_backend(Some(&t), "detector.backend", &ctx, model.path())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("must be an array"), "{e}");
    }

    #[test]
    fn missing_model_file_is_an_io_error_naming_it() {
        let ctx = BuildContext::new("t.toml");
        let t = table("kind = \"test-echo\"");
        let e = load_backend(
            Some(&t),
            "detector.backend",
            &ctx,
            Path::new("/nonexistent/m.onnx"),
        )
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("/nonexistent/m.onnx"), "{e}");
    }

    #[test]
    fn auto_takes_only_threads_and_records_what_it_chose() {
        let ctx = BuildContext::new("t.toml");
        let t = table("kind = \"auto\"\nlibrary = \"x.so\"");
        let e = load_backend(Some(&t), "detector.backend", &ctx, Path::new("m.onnx"))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("`auto` takes only `threads`") && e.contains("library"),
            "{e}"
        );
        // None of ort, native, tract is registered in this crate's tests: nothing can load.
        let t = table("kind = \"auto\"\nthreads = 2");
        let e = load_backend(Some(&t), "detector.backend", &ctx, Path::new("m.onnx"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("no backend could load"), "{e}");
        // A configured kind is recorded with its reason.
        take_choices();
        let t = table("kind = \"test-echo\"");
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
        load_backend(Some(&t), "segmenter.backend", &ctx, &file).unwrap();
        let choices = take_choices();
        assert!(
            choices.iter().any(|c| c.at == "segmenter.backend"
                && c.kind == "test-echo"
                && c.why == "as configured"),
            "{choices:?}"
        );
    }
}
