//! TOML config to a running tracking pipeline
