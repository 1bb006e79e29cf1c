//! The error type shared by the core and by plugins.

use std::path::PathBuf;

/// Result with the core [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong while building or running a ROTrack pipeline.
///
/// Every variant names where the problem is: a file and line, a config table, a frame, a component.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A component kind that no plugin registered for this role.
    #[error("unknown kind `{kind}` for {role} in {source_name}; registered: {registered}")]
    UnknownKind {
        /// The TOML path of the table (e.g. `motion.smoother`).
        role: String,
        /// The requested kind.
        kind: String,
        /// The config file (or `<inline>`).
        source_name: String,
        /// The kinds registered for this role, comma separated.
        registered: String,
    },
    /// A component table without a `kind` key.
    #[error("missing `kind` for {role} in {source_name}; registered: {registered}")]
    MissingKind {
        /// The TOML path of the table.
        role: String,
        /// The config file.
        source_name: String,
        /// The kinds registered for this role.
        registered: String,
    },
    /// A component config that does not deserialize (unknown field, wrong type, bad value).
    #[error(
        "invalid config for {role}{} in {source_name}: {message}",
        if kind.is_empty() { String::new() } else { format!(" `{kind}`") }
    )]
    Config {
        /// The TOML path of the table.
        role: String,
        /// The component kind.
        kind: String,
        /// The config file.
        source_name: String,
        /// What is wrong, naming the field.
        message: String,
    },
    /// A text file with a malformed line.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when the problem is not on one line).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// An I/O error on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Bad input on one frame (size mismatch, corrupt image, empty frame where one is needed, ...).
    #[error("frame {frame}: {message}")]
    Frame {
        /// 1-based frame index.
        frame: u32,
        /// What is wrong.
        message: String,
    },
    /// Bad input in a recording (MCAP, ROS bag): the file, the topic and the message's 0-based
    /// index on that topic (when the problem is one message).
    #[error("{}: {}{message}", path.display(), recording_place(topic, *index))]
    Recording {
        /// The recording file.
        path: PathBuf,
        /// The topic (empty when the problem is the file itself).
        topic: String,
        /// 0-based index of the message on its topic, when one message is at fault.
        index: Option<u64>,
        /// What is wrong.
        message: String,
    },
    /// A failure inside a component, with the component named.
    #[error("{component}: {message}")]
    Component {
        /// The component (e.g. `motion imu`).
        component: String,
        /// What went wrong.
        message: String,
    },
    /// A plugin's own error, wrapped with the component named.
    #[error("{component}: {source}")]
    Plugin {
        /// The component (e.g. `detector yolox`).
        component: String,
        /// The plugin's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// A parse error at `path:line`.
    pub fn parse(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            message: message.into(),
        }
    }

    /// A failure of the named component.
    pub fn component(component: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Component {
            component: component.into(),
            message: message.into(),
        }
    }

    /// Wraps a plugin error, naming the component.
    pub fn plugin(
        component: impl Into<String>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        Error::Plugin {
            component: component.into(),
            source: Box::new(source),
        }
    }

    /// Bad input in a recording: `topic` may be empty (the file itself), `index` is the message's
    /// 0-based index on its topic.
    pub fn recording(
        path: impl Into<PathBuf>,
        topic: impl Into<String>,
        index: Option<u64>,
        message: impl Into<String>,
    ) -> Self {
        Error::Recording {
            path: path.into(),
            topic: topic.into(),
            index,
            message: message.into(),
        }
    }

    /// A problem on one frame.
    pub fn frame(frame: u32, message: impl Into<String>) -> Self {
        Error::Frame {
            frame,
            message: message.into(),
        }
    }
}

fn recording_place(topic: &str, index: Option<u64>) -> String {
    match (topic.is_empty(), index) {
        (true, _) => String::new(),
        (false, None) => format!("topic {topic}: "),
        (false, Some(i)) => format!("topic {topic} message {i}: "),
    }
}
