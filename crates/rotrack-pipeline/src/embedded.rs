//! The config files of `configs/` built into the binaries, in one place: the variants of
//! `configs/ablation/` (which `rotrack demo` runs) and every file their `base` chains name (which
//! include the configs the Python package offers by name). Read them with
//! [`PipelineConfig::from_embedded`](crate::PipelineConfig::from_embedded)`(`[`CONFIGS`]`, path)`.

/// `configs/<path>` of each listed path as `(path, text)`, read at build time.
macro_rules! embed_configs {
    ($($path:literal),* $(,)?) => {
        &[$(($path, include_str!(concat!("../../../configs/", $path)))),*]
    };
}

/// The embedded config files as `(path relative to configs/, text)`: the `ablation/` variants in
/// table order ([`ablation_variants`]), then every file their `base` chains name.
pub const CONFIGS: &[(&str, &str)] = embed_configs![
    "ablation/bytetrack.toml",
    "ablation/botsort.toml",
    "ablation/botsort-ecc.toml",
    "ablation/botsort-orb.toml",
    "ablation/botsort-sof.toml",
    "ablation/rotrack-imu.toml",
    "ablation/rotrack-imu-centre.toml",
    "ablation/rotrack-imu-rotation.toml",
    "ablation/rotrack-no-rmc.toml",
    "ablation/rotrack-gyroflow.toml",
    "ablation/rotrack-gyroflow-online.toml",
    "ablation/botsort-true-warps.toml",
    "bytetrack.toml",
    "botsort.toml",
    "botsort-ecc.toml",
    "botsort-orb.toml",
    "botsort-sof.toml",
    "botsort-replay.toml",
    "rotrack.toml",
    "rotrack-rotation.toml",
    "rotrack-gyroflow.toml",
];

/// The text of the embedded file `configs/<path>`, if it is embedded.
pub fn get(path: &str) -> Option<&'static str> {
    CONFIGS.iter().find(|(p, _)| *p == path).map(|(_, t)| *t)
}

/// The embedded files of `configs/ablation/`, in table order: the variants `rotrack demo` compares
/// (exactly what `rotrack ablate --configs configs/ablation` runs).
pub fn ablation_variants() -> impl Iterator<Item = &'static str> {
    CONFIGS
        .iter()
        .map(|(path, _)| *path)
        .filter(|path| path.starts_with("ablation/"))
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;
    use std::path::{Path, PathBuf};

    use super::{ablation_variants, get, CONFIGS};
    use crate::PipelineConfig;

    fn configs_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
    }

    /// The embedded path a `base` in the embedded file `from` refers to.
    fn base_of(from: &str, base: &str) -> String {
        let mut parts: Vec<&str> = from.split('/').collect();
        parts.pop();
        for p in base.split('/') {
            match p {
                "." => {}
                ".." => {
                    parts.pop();
                }
                p => parts.push(p),
            }
        }
        parts.join("/")
    }

    fn text(path: &str) -> &'static str {
        get(path).unwrap_or_else(|| panic!("`{path}` is not embedded"))
    }

    #[test]
    fn the_variants_are_every_ablation_config() {
        let on_disk: BTreeSet<String> = std::fs::read_dir(configs_dir().join("ablation"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".toml"))
            .map(|n| format!("ablation/{n}"))
            .collect();
        let shown: BTreeSet<String> = ablation_variants().map(|p| p.to_string()).collect();
        assert_eq!(
            shown.len(),
            ablation_variants().count(),
            "a variant is listed twice"
        );
        assert_eq!(
            shown, on_disk,
            "the demo shows every file of configs/ablation"
        );
    }

    #[test]
    fn the_embedded_list_is_the_variants_and_their_base_chains() {
        let mut needed = BTreeSet::new();
        for v in ablation_variants() {
            let mut path = v.to_string();
            while needed.insert(path.clone()) {
                let table: toml::Table = text(&path).parse().unwrap();
                match table.get("base").and_then(|b| b.as_str()) {
                    Some(b) => path = base_of(&path, b),
                    None => break,
                }
            }
        }
        let embedded: BTreeSet<String> = CONFIGS.iter().map(|(p, _)| p.to_string()).collect();
        assert_eq!(embedded.len(), CONFIGS.len(), "a file is embedded twice");
        assert_eq!(
            embedded, needed,
            "embed exactly the variants and their bases"
        );
        for (path, text) in CONFIGS {
            let disk = std::fs::read_to_string(configs_dir().join(path)).unwrap();
            assert_eq!(*text, disk, "configs/{path}");
        }
        assert_eq!(get("nope.toml"), None);
    }

    #[test]
    fn embedded_variants_resolve_as_their_files_do() {
        for v in ablation_variants() {
            let e = PipelineConfig::from_embedded(CONFIGS, v).unwrap();
            let f = PipelineConfig::from_file(&configs_dir().join(v)).unwrap();
            assert_eq!(e.name, f.name, "{v}");
            assert_eq!(e.description, f.description, "{v}");
            assert_eq!(e.detector, f.detector, "{v}");
            assert_eq!(e.motion, f.motion, "{v}");
            assert_eq!(e.associator, f.associator, "{v}");
            assert_eq!(
                format!("{:?}", e.tracker),
                format!("{:?}", f.tracker),
                "{v}"
            );
            assert_eq!(e.locate, f.locate, "{v}");
            assert_eq!(e.occlusion, f.occlusion, "{v}");
            assert_eq!(e.segmenter, f.segmenter, "{v}");
        }
    }
}
