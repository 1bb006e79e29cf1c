//! # rotrack-testkit
//!
//! Helpers of ROTrack's tests and benchmarks, written once: the shared reference data
//! ([`shared_or_skip`], with `ROTRACK_REQUIRE_SHARED=1` turning a skip into a failure), a seeded
//! generator ([`Lcg`]), a text mutator for the parser fuzz tests ([`mutate`]), scratch folders
//! ([`scratch`]), the CMC evaluation harness ([`eval`]) and the video tests' PyAV ([`pyav_python`]).
//!
//! Dev-only (`publish = false`): crates take it as a dev-dependency. It depends on `rotrack-core`,
//! `rotrack-mot` and `rotrack-imgproc`: those crates' own unit tests may use its generator,
//! mutator and scratch folders (a dev-dependency cycle that cargo allows) but not its types that
//! name theirs (their integration tests and benches can).

pub mod eval;
mod pyav;
mod rng;
mod scratch;
pub mod segmenters;
mod shared;

pub use pyav::{pyav_codec_script, pyav_python, PYAV_ENV};
pub use rng::{mutate, mutate_bytes, mutate_tokens, Lcg, MUTATION_ALPHABET};
pub use scratch::{scratch, unique_scratch};
pub use shared::{
    ort_library, ort_library_or_skip, require_shared, shared_dir, shared_files_or_skip,
    shared_or_skip, skip_or_fail, workspace_root, REQUIRE_SHARED_ENV, SHARED_ENV,
};
