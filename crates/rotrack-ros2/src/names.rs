//! ROS 2 names: resolving relative (`x`), private (`~/x`) and absolute (`/x`) topic names against a
//! node's namespace and name, and `from:=to` remapping, as `rclcpp` does.

use crate::error::Ros2Error;

/// Checks a namespace (`/` or `/a/b`) and returns it without a trailing slash (`""` for the root).
pub fn check_namespace(ns: &str) -> Result<String, Ros2Error> {
    let trimmed = ns.trim_end_matches('/');
    if !ns.starts_with('/') {
        return Err(Ros2Error::Setup(format!(
            "namespace `{ns}` must be absolute (start with `/`)"
        )));
    }
    if !trimmed.is_empty() {
        check_tokens(&trimmed[1..], ns)?;
    }
    Ok(trimmed.to_string())
}

/// Checks a node name: one token of letters, digits and `_`, not starting with a digit.
pub fn check_node_name(name: &str) -> Result<(), Ros2Error> {
    if name.contains('/') || name.is_empty() {
        return Err(Ros2Error::Setup(format!(
            "node name `{name}` must be one non-empty token without `/`"
        )));
    }
    check_tokens(name, name)
}

fn check_tokens(path: &str, whole: &str) -> Result<(), Ros2Error> {
    for tok in path.split('/') {
        let ok = !tok.is_empty()
            && tok.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && !tok.starts_with(|c: char| c.is_ascii_digit());
        if !ok {
            return Err(Ros2Error::Setup(format!(
                "`{whole}` is not a valid ROS 2 name: each part needs letters, digits or `_`, \
                 not starting with a digit, and no empty parts (`//`)"
            )));
        }
    }
    Ok(())
}

/// Resolves `name` for the node `node` in namespace `ns` (as returned by [`check_namespace`]):
/// `/x` stays, `~/x` (or `~`) becomes `<ns>/<node>/x`, `x` becomes `<ns>/x`.
pub fn resolve(name: &str, ns: &str, node: &str) -> Result<String, Ros2Error> {
    let out = if let Some(rest) = name.strip_prefix('~') {
        let rest = rest.trim_start_matches('/');
        if rest.is_empty() {
            format!("{ns}/{node}")
        } else {
            format!("{ns}/{node}/{rest}")
        }
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{ns}/{name}")
    };
    if out.len() > 1 && out.ends_with('/') {
        return Err(Ros2Error::Setup(format!(
            "topic `{name}` must not end with `/`"
        )));
    }
    check_tokens(&out[1..], name)?;
    Ok(out)
}

/// `from:=to` remapping rules, applied to resolved names.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Remaps(Vec<(String, String)>);

impl Remaps {
    /// Parses `from:=to` rules (both resolved against `ns`/`node` like topic names).
    pub fn parse(rules: &[String], ns: &str, node: &str) -> Result<Self, Ros2Error> {
        let mut out = Vec::new();
        for r in rules {
            let Some((from, to)) = r.split_once(":=") else {
                return Err(Ros2Error::Setup(format!(
                    "remap `{r}` is not of the form `from:=to`"
                )));
            };
            out.push((resolve(from, ns, node)?, resolve(to, ns, node)?));
        }
        Ok(Remaps(out))
    }

    /// The name after the first rule whose `from` equals it (unchanged when none does).
    pub fn apply(&self, resolved: &str) -> String {
        self.0
            .iter()
            .find(|(f, _)| f == resolved)
            .map_or_else(|| resolved.to_string(), |(_, t)| t.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_as_ros2_does() {
        let ns = check_namespace("/").unwrap();
        assert_eq!(ns, "");
        assert_eq!(
            resolve("~/tracks", &ns, "rotrack").unwrap(),
            "/rotrack/tracks"
        );
        assert_eq!(resolve("~", &ns, "rotrack").unwrap(), "/rotrack");
        assert_eq!(resolve("tracks", &ns, "rotrack").unwrap(), "/tracks");
        assert_eq!(
            resolve("/camera/imu", &ns, "rotrack").unwrap(),
            "/camera/imu"
        );
        let ns = check_namespace("/robot1/").unwrap();
        assert_eq!(ns, "/robot1");
        assert_eq!(
            resolve("~/tracks", &ns, "rotrack").unwrap(),
            "/robot1/rotrack/tracks"
        );
        assert_eq!(
            resolve("camera/imu", &ns, "n").unwrap(),
            "/robot1/camera/imu"
        );
    }

    #[test]
    fn bad_names_are_refused() {
        assert!(check_namespace("robot").is_err());
        assert!(check_namespace("/a//b").is_err());
        assert!(check_node_name("a/b").is_err());
        assert!(check_node_name("1node").is_err());
        assert!(check_node_name("").is_err());
        assert!(resolve("/a b", "", "n").is_err());
        assert!(resolve("/a/", "", "n").is_err());
        assert!(resolve("/9a", "", "n").is_err());
    }

    #[test]
    fn remaps_apply_to_resolved_names() {
        let r = Remaps::parse(
            &["/camera/imu:=/imu/data".into(), "~/tracks:=/tracks".into()],
            "",
            "rotrack",
        )
        .unwrap();
        assert_eq!(r.apply("/camera/imu"), "/imu/data");
        assert_eq!(r.apply("/rotrack/tracks"), "/tracks");
        assert_eq!(r.apply("/other"), "/other");
        assert!(Remaps::parse(&["/a=/b".into()], "", "n").is_err());
    }
}
