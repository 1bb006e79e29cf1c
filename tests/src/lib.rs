//! Shared helpers for the integration tests (locating ../shared, skipping with a reason).
